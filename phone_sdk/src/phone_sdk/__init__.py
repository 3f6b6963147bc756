"""Rendezvous phone SDK: the rider's side of the rendezvous.

Turns Core-Motion-style (or Android) motion samples into filtered, UTC-stamped 100 Hz batches,
issues selective consent grants for one ride and one vehicle, seals the stream so only that
vehicle can read it, and publishes it over Zenoh. An app needs only the names below
(docs/phone_sdk.md, "Hello world")::

    from phone_sdk import DeviceKey, MatchNotice, PhoneSender, PhoneSenderOptions, ShowPrompt
"""

from shared_proto.grant_id import GrantId
from shared_proto.imu.checks import ImuInputError

from phone_sdk.consent import ConsentError, DeviceKey, InvalidVehicleKeyError
from phone_sdk.match_notice import Decision, MatchNotice, PixelBox
from phone_sdk.motion import MotionStatus
from phone_sdk.sender import (
    MatchCallback,
    MotionCallback,
    PhoneSender,
    PhoneSenderOptions,
    SenderStats,
    ShowCallback,
    UtcClock,
)
from phone_sdk.show import Gesture, ShowPrompt, ShowRejectReason

__all__ = [
    "ConsentError",
    "Decision",
    "DeviceKey",
    "Gesture",
    "GrantId",
    "ImuInputError",
    "InvalidVehicleKeyError",
    "MatchCallback",
    "MatchNotice",
    "MotionCallback",
    "MotionStatus",
    "PhoneSender",
    "PhoneSenderOptions",
    "PixelBox",
    "SenderStats",
    "ShowCallback",
    "ShowPrompt",
    "ShowRejectReason",
    "UtcClock",
]
