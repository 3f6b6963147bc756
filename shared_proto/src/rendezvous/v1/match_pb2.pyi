from rendezvous.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Decision(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    DECISION_UNSPECIFIED: _ClassVar[Decision]
    DECISION_MATCH: _ClassVar[Decision]
    DECISION_UNCERTAIN: _ClassVar[Decision]
    DECISION_INSUFFICIENT_MOTION: _ClassVar[Decision]
    DECISION_NOT_VISIBLE: _ClassVar[Decision]

class GestureKind(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    GESTURE_KIND_UNSPECIFIED: _ClassVar[GestureKind]
    GESTURE_KIND_RAISE: _ClassVar[GestureKind]
    GESTURE_KIND_SHAKE: _ClassVar[GestureKind]
DECISION_UNSPECIFIED: Decision
DECISION_MATCH: Decision
DECISION_UNCERTAIN: Decision
DECISION_INSUFFICIENT_MOTION: Decision
DECISION_NOT_VISIBLE: Decision
GESTURE_KIND_UNSPECIFIED: GestureKind
GESTURE_KIND_RAISE: GestureKind
GESTURE_KIND_SHAKE: GestureKind

class MatchResult(_message.Message):
    __slots__ = ("ride_id", "vehicle_id", "grant_id", "decision", "track_id", "box", "confidence", "window_start_utc_ns", "window_end_utc_ns", "sequence")
    RIDE_ID_FIELD_NUMBER: _ClassVar[int]
    VEHICLE_ID_FIELD_NUMBER: _ClassVar[int]
    GRANT_ID_FIELD_NUMBER: _ClassVar[int]
    DECISION_FIELD_NUMBER: _ClassVar[int]
    TRACK_ID_FIELD_NUMBER: _ClassVar[int]
    BOX_FIELD_NUMBER: _ClassVar[int]
    CONFIDENCE_FIELD_NUMBER: _ClassVar[int]
    WINDOW_START_UTC_NS_FIELD_NUMBER: _ClassVar[int]
    WINDOW_END_UTC_NS_FIELD_NUMBER: _ClassVar[int]
    SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    ride_id: str
    vehicle_id: str
    grant_id: bytes
    decision: Decision
    track_id: int
    box: _common_pb2.Box
    confidence: float
    window_start_utc_ns: int
    window_end_utc_ns: int
    sequence: int
    def __init__(self, ride_id: _Optional[str] = ..., vehicle_id: _Optional[str] = ..., grant_id: _Optional[bytes] = ..., decision: _Optional[_Union[Decision, str]] = ..., track_id: _Optional[int] = ..., box: _Optional[_Union[_common_pb2.Box, _Mapping]] = ..., confidence: _Optional[float] = ..., window_start_utc_ns: _Optional[int] = ..., window_end_utc_ns: _Optional[int] = ..., sequence: _Optional[int] = ...) -> None: ...

class SignedMatchResult(_message.Message):
    __slots__ = ("result", "signature")
    RESULT_FIELD_NUMBER: _ClassVar[int]
    SIGNATURE_FIELD_NUMBER: _ClassVar[int]
    result: bytes
    signature: bytes
    def __init__(self, result: _Optional[bytes] = ..., signature: _Optional[bytes] = ...) -> None: ...

class Gesture(_message.Message):
    __slots__ = ("kind", "beat_offsets_ms")
    KIND_FIELD_NUMBER: _ClassVar[int]
    BEAT_OFFSETS_MS_FIELD_NUMBER: _ClassVar[int]
    kind: GestureKind
    beat_offsets_ms: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, kind: _Optional[_Union[GestureKind, str]] = ..., beat_offsets_ms: _Optional[_Iterable[int]] = ...) -> None: ...

class ShowRequest(_message.Message):
    __slots__ = ("ride_id", "vehicle_id", "grant_id", "nonce", "gesture", "start_utc_ns", "deadline_utc_ns", "sequence")
    RIDE_ID_FIELD_NUMBER: _ClassVar[int]
    VEHICLE_ID_FIELD_NUMBER: _ClassVar[int]
    GRANT_ID_FIELD_NUMBER: _ClassVar[int]
    NONCE_FIELD_NUMBER: _ClassVar[int]
    GESTURE_FIELD_NUMBER: _ClassVar[int]
    START_UTC_NS_FIELD_NUMBER: _ClassVar[int]
    DEADLINE_UTC_NS_FIELD_NUMBER: _ClassVar[int]
    SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    ride_id: str
    vehicle_id: str
    grant_id: bytes
    nonce: bytes
    gesture: Gesture
    start_utc_ns: int
    deadline_utc_ns: int
    sequence: int
    def __init__(self, ride_id: _Optional[str] = ..., vehicle_id: _Optional[str] = ..., grant_id: _Optional[bytes] = ..., nonce: _Optional[bytes] = ..., gesture: _Optional[_Union[Gesture, _Mapping]] = ..., start_utc_ns: _Optional[int] = ..., deadline_utc_ns: _Optional[int] = ..., sequence: _Optional[int] = ...) -> None: ...

class SignedShowRequest(_message.Message):
    __slots__ = ("request", "signature")
    REQUEST_FIELD_NUMBER: _ClassVar[int]
    SIGNATURE_FIELD_NUMBER: _ClassVar[int]
    request: bytes
    signature: bytes
    def __init__(self, request: _Optional[bytes] = ..., signature: _Optional[bytes] = ...) -> None: ...
