"""Rendezvous vehicle SDK: the dashcam computer's side of the rendezvous.

Receives and checks a rider's sealed IMU stream, detects and tracks people in the camera's view,
computes their motion features, runs the ONNX encoders, decides which person carries the phone
and sends the result back. A dashcam service needs only the names below (docs/vehicle_sdk.md, "Hello world")::

    from vehicle_sdk import Vehicle, VehicleOptions
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

# Each public name and the module it lives in: imported on first use (PEP 562), so that ``python -m vehicle_sdk
# keygen`` or ``import vehicle_sdk.receiver`` do not load OpenCV and onnxruntime.
_EXPORTS = {
    "CameraSource": "vehicle_sdk.perception.sources",
    "Decision": "vehicle_sdk.matching",
    "DecisionCallback": "vehicle_sdk.vehicle",
    "DeletedCallback": "vehicle_sdk.vehicle",
    "DeletionReason": "vehicle_sdk.receiver",
    "Frame": "vehicle_sdk.perception.types",
    "FrameSourceError": "vehicle_sdk.perception.sources",
    "FrontEndConfig": "vehicle_sdk.perception.config",
    "GrantId": "shared_proto.grant_id",
    "LiveDecision": "vehicle_sdk.live",
    "ModelCardError": "vehicle_sdk.encoders",
    "ModelsMissingError": "vehicle_sdk.encoders",
    "RidesCallback": "vehicle_sdk.vehicle",
    "RidesChange": "vehicle_sdk.rides_file",
    "RunningMode": "vehicle_sdk.vehicle",
    "ShowPolicyOptions": "vehicle_sdk.show_policy",
    "Vehicle": "vehicle_sdk.vehicle",
    "VehicleKeyFileError": "vehicle_sdk.vehicle_keys",
    "VehicleKeys": "vehicle_sdk.vehicle_keys",
    "VehicleOptions": "vehicle_sdk.vehicle",
    "VideoFileSource": "vehicle_sdk.perception.sources",
    "WindowResult": "vehicle_sdk.results_file",
}

__all__ = sorted(_EXPORTS)

if TYPE_CHECKING:
    from shared_proto.grant_id import GrantId

    from vehicle_sdk.encoders import ModelCardError, ModelsMissingError
    from vehicle_sdk.live import LiveDecision
    from vehicle_sdk.matching import Decision
    from vehicle_sdk.perception.config import FrontEndConfig
    from vehicle_sdk.perception.sources import CameraSource, FrameSourceError, VideoFileSource
    from vehicle_sdk.perception.types import Frame
    from vehicle_sdk.receiver import DeletionReason
    from vehicle_sdk.results_file import WindowResult
    from vehicle_sdk.rides_file import RidesChange
    from vehicle_sdk.show_policy import ShowPolicyOptions
    from vehicle_sdk.vehicle import (DecisionCallback, DeletedCallback, RidesCallback, RunningMode, Vehicle,
                                     VehicleOptions)
    from vehicle_sdk.vehicle_keys import VehicleKeyFileError, VehicleKeys


def __getattr__(name: str) -> object:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'vehicle_sdk' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
