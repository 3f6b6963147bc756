from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class ClockProbe(_message.Message):
    __slots__ = ("probe_id", "vehicle_send_utc_ns", "challenge")
    PROBE_ID_FIELD_NUMBER: _ClassVar[int]
    VEHICLE_SEND_UTC_NS_FIELD_NUMBER: _ClassVar[int]
    CHALLENGE_FIELD_NUMBER: _ClassVar[int]
    probe_id: int
    vehicle_send_utc_ns: int
    challenge: bytes
    def __init__(self, probe_id: _Optional[int] = ..., vehicle_send_utc_ns: _Optional[int] = ..., challenge: _Optional[bytes] = ...) -> None: ...

class ClockReply(_message.Message):
    __slots__ = ("probe_id", "vehicle_send_utc_ns", "phone_receive_utc_ns", "phone_send_utc_ns", "challenge")
    PROBE_ID_FIELD_NUMBER: _ClassVar[int]
    VEHICLE_SEND_UTC_NS_FIELD_NUMBER: _ClassVar[int]
    PHONE_RECEIVE_UTC_NS_FIELD_NUMBER: _ClassVar[int]
    PHONE_SEND_UTC_NS_FIELD_NUMBER: _ClassVar[int]
    CHALLENGE_FIELD_NUMBER: _ClassVar[int]
    probe_id: int
    vehicle_send_utc_ns: int
    phone_receive_utc_ns: int
    phone_send_utc_ns: int
    challenge: bytes
    def __init__(self, probe_id: _Optional[int] = ..., vehicle_send_utc_ns: _Optional[int] = ..., phone_receive_utc_ns: _Optional[int] = ..., phone_send_utc_ns: _Optional[int] = ..., challenge: _Optional[bytes] = ...) -> None: ...
