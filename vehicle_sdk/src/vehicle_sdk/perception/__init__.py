"""The vehicle's eyes: frame sources, person detection, tracking, shoulders, dense flow, temporal superpixels.

Each stage sits behind a small protocol (one verb per stage) with a default backend; the pure feature
code in :mod:`vehicle_sdk.features` turns their per-frame outputs into the per-window features of docs/contracts.md.
"""
