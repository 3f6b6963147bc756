"""The vehicle's end of the wire: consented, sealed IMU in; signed MatchResults out.

Pure core (no I/O): :mod:`.consent` (grant and revocation checks), :mod:`.batches` (opening a
SealedBatch), :mod:`.sequence_window` (replay and reorder), :mod:`.imu_buffer` (per-grant UTC ring),
:mod:`.clock_offset` (NTP-style phone clock offset), :mod:`.results` (signing), :mod:`.core` (the
state machine with retention) and :mod:`.rejections` (reasons, counters, JSON log lines).
Adapters at the rim: :mod:`.vehicle_receiver` (Zenoh) and :mod:`.debug_recording` (opt-in files).
"""

from vehicle_sdk.receiver.clock_offset import ClockOffset
from vehicle_sdk.receiver.core import CoreLimits, DeletionReason, ReceivedImuWindow, ReceiverCore
from vehicle_sdk.receiver.rejections import RejectReason, Rejected
from vehicle_sdk.receiver.vehicle_receiver import VehicleReceiver, VehicleReceiverOptions

__all__ = [
    "ClockOffset",
    "CoreLimits",
    "DeletionReason",
    "ReceivedImuWindow",
    "ReceiverCore",
    "RejectReason",
    "Rejected",
    "VehicleReceiver",
    "VehicleReceiverOptions",
]
