from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class RideTicket(_message.Message):
    __slots__ = ("ride_id", "rider_public_key_ed25519", "vehicle_id", "not_before_utc_ns", "not_after_utc_ns")
    RIDE_ID_FIELD_NUMBER: _ClassVar[int]
    RIDER_PUBLIC_KEY_ED25519_FIELD_NUMBER: _ClassVar[int]
    VEHICLE_ID_FIELD_NUMBER: _ClassVar[int]
    NOT_BEFORE_UTC_NS_FIELD_NUMBER: _ClassVar[int]
    NOT_AFTER_UTC_NS_FIELD_NUMBER: _ClassVar[int]
    ride_id: str
    rider_public_key_ed25519: bytes
    vehicle_id: str
    not_before_utc_ns: int
    not_after_utc_ns: int
    def __init__(self, ride_id: _Optional[str] = ..., rider_public_key_ed25519: _Optional[bytes] = ..., vehicle_id: _Optional[str] = ..., not_before_utc_ns: _Optional[int] = ..., not_after_utc_ns: _Optional[int] = ...) -> None: ...

class SignedRideTicket(_message.Message):
    __slots__ = ("ticket", "signature")
    TICKET_FIELD_NUMBER: _ClassVar[int]
    SIGNATURE_FIELD_NUMBER: _ClassVar[int]
    ticket: bytes
    signature: bytes
    def __init__(self, ticket: _Optional[bytes] = ..., signature: _Optional[bytes] = ...) -> None: ...

class BookingPublicKey(_message.Message):
    __slots__ = ("booking_id", "signing_key_ed25519")
    BOOKING_ID_FIELD_NUMBER: _ClassVar[int]
    SIGNING_KEY_ED25519_FIELD_NUMBER: _ClassVar[int]
    booking_id: str
    signing_key_ed25519: bytes
    def __init__(self, booking_id: _Optional[str] = ..., signing_key_ed25519: _Optional[bytes] = ...) -> None: ...
