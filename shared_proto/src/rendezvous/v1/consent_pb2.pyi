from rendezvous.v1 import booking_pb2 as _booking_pb2
from rendezvous.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Purpose(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    PURPOSE_UNSPECIFIED: _ClassVar[Purpose]
    PURPOSE_RENDEZVOUS: _ClassVar[Purpose]
PURPOSE_UNSPECIFIED: Purpose
PURPOSE_RENDEZVOUS: Purpose

class ConsentGrant(_message.Message):
    __slots__ = ("ride_id", "grant_id", "rider_public_key_ed25519", "vehicle", "fields", "not_before_utc_ns", "not_after_utc_ns", "purpose", "issued_utc_ns", "batch_key", "ticket")
    RIDE_ID_FIELD_NUMBER: _ClassVar[int]
    GRANT_ID_FIELD_NUMBER: _ClassVar[int]
    RIDER_PUBLIC_KEY_ED25519_FIELD_NUMBER: _ClassVar[int]
    VEHICLE_FIELD_NUMBER: _ClassVar[int]
    FIELDS_FIELD_NUMBER: _ClassVar[int]
    NOT_BEFORE_UTC_NS_FIELD_NUMBER: _ClassVar[int]
    NOT_AFTER_UTC_NS_FIELD_NUMBER: _ClassVar[int]
    PURPOSE_FIELD_NUMBER: _ClassVar[int]
    ISSUED_UTC_NS_FIELD_NUMBER: _ClassVar[int]
    BATCH_KEY_FIELD_NUMBER: _ClassVar[int]
    TICKET_FIELD_NUMBER: _ClassVar[int]
    ride_id: str
    grant_id: bytes
    rider_public_key_ed25519: bytes
    vehicle: _common_pb2.VehiclePublicKey
    fields: _containers.RepeatedScalarFieldContainer[_common_pb2.ImuField]
    not_before_utc_ns: int
    not_after_utc_ns: int
    purpose: Purpose
    issued_utc_ns: int
    batch_key: bytes
    ticket: _booking_pb2.SignedRideTicket
    def __init__(self, ride_id: _Optional[str] = ..., grant_id: _Optional[bytes] = ..., rider_public_key_ed25519: _Optional[bytes] = ..., vehicle: _Optional[_Union[_common_pb2.VehiclePublicKey, _Mapping]] = ..., fields: _Optional[_Iterable[_Union[_common_pb2.ImuField, str]]] = ..., not_before_utc_ns: _Optional[int] = ..., not_after_utc_ns: _Optional[int] = ..., purpose: _Optional[_Union[Purpose, str]] = ..., issued_utc_ns: _Optional[int] = ..., batch_key: _Optional[bytes] = ..., ticket: _Optional[_Union[_booking_pb2.SignedRideTicket, _Mapping]] = ...) -> None: ...

class SignedGrant(_message.Message):
    __slots__ = ("grant", "signature")
    GRANT_FIELD_NUMBER: _ClassVar[int]
    SIGNATURE_FIELD_NUMBER: _ClassVar[int]
    grant: bytes
    signature: bytes
    def __init__(self, grant: _Optional[bytes] = ..., signature: _Optional[bytes] = ...) -> None: ...

class Revocation(_message.Message):
    __slots__ = ("ride_id", "grant_id", "revoked_utc_ns")
    RIDE_ID_FIELD_NUMBER: _ClassVar[int]
    GRANT_ID_FIELD_NUMBER: _ClassVar[int]
    REVOKED_UTC_NS_FIELD_NUMBER: _ClassVar[int]
    ride_id: str
    grant_id: bytes
    revoked_utc_ns: int
    def __init__(self, ride_id: _Optional[str] = ..., grant_id: _Optional[bytes] = ..., revoked_utc_ns: _Optional[int] = ...) -> None: ...

class SignedRevocation(_message.Message):
    __slots__ = ("revocation", "signature")
    REVOCATION_FIELD_NUMBER: _ClassVar[int]
    SIGNATURE_FIELD_NUMBER: _ClassVar[int]
    revocation: bytes
    signature: bytes
    def __init__(self, revocation: _Optional[bytes] = ..., signature: _Optional[bytes] = ...) -> None: ...

class ConsentMessage(_message.Message):
    __slots__ = ("sealed_grant", "sealed_revocation")
    SEALED_GRANT_FIELD_NUMBER: _ClassVar[int]
    SEALED_REVOCATION_FIELD_NUMBER: _ClassVar[int]
    sealed_grant: bytes
    sealed_revocation: _common_pb2.Sealed
    def __init__(self, sealed_grant: _Optional[bytes] = ..., sealed_revocation: _Optional[_Union[_common_pb2.Sealed, _Mapping]] = ...) -> None: ...
