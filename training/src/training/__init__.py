"""Rendezvous training: simulator, datasets, encoders, baselines, evaluation and export.

Feature extraction is not here: it is imported from :mod:`vehicle_sdk`, so the models learn on
exactly what the vehicle computes.
"""
