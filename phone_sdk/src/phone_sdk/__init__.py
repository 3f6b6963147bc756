"""Rendezvous phone SDK: the rider's side of the rendezvous.

Turns Core-Motion-style (or Android) motion samples into filtered, UTC-stamped 100 Hz batches,
issues selective consent grants for one ride and one vehicle, seals the stream so only that
vehicle can read it, and publishes it over Zenoh.
"""
