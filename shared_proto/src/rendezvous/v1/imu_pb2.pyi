from rendezvous.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class ImuBatch(_message.Message):
    __slots__ = ("sequence", "first_sample_utc_ns", "sample_period_ns", "sample_count", "fields", "acceleration_scale", "rotation_rate_scale", "acceleration_delta_counts", "rotation_rate_delta_counts", "gap_mask", "clock_uncertainty_ns", "padding")
    SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    FIRST_SAMPLE_UTC_NS_FIELD_NUMBER: _ClassVar[int]
    SAMPLE_PERIOD_NS_FIELD_NUMBER: _ClassVar[int]
    SAMPLE_COUNT_FIELD_NUMBER: _ClassVar[int]
    FIELDS_FIELD_NUMBER: _ClassVar[int]
    ACCELERATION_SCALE_FIELD_NUMBER: _ClassVar[int]
    ROTATION_RATE_SCALE_FIELD_NUMBER: _ClassVar[int]
    ACCELERATION_DELTA_COUNTS_FIELD_NUMBER: _ClassVar[int]
    ROTATION_RATE_DELTA_COUNTS_FIELD_NUMBER: _ClassVar[int]
    GAP_MASK_FIELD_NUMBER: _ClassVar[int]
    CLOCK_UNCERTAINTY_NS_FIELD_NUMBER: _ClassVar[int]
    PADDING_FIELD_NUMBER: _ClassVar[int]
    sequence: int
    first_sample_utc_ns: int
    sample_period_ns: int
    sample_count: int
    fields: _containers.RepeatedScalarFieldContainer[_common_pb2.ImuField]
    acceleration_scale: float
    rotation_rate_scale: float
    acceleration_delta_counts: _containers.RepeatedScalarFieldContainer[int]
    rotation_rate_delta_counts: _containers.RepeatedScalarFieldContainer[int]
    gap_mask: bytes
    clock_uncertainty_ns: int
    padding: bytes
    def __init__(self, sequence: _Optional[int] = ..., first_sample_utc_ns: _Optional[int] = ..., sample_period_ns: _Optional[int] = ..., sample_count: _Optional[int] = ..., fields: _Optional[_Iterable[_Union[_common_pb2.ImuField, str]]] = ..., acceleration_scale: _Optional[float] = ..., rotation_rate_scale: _Optional[float] = ..., acceleration_delta_counts: _Optional[_Iterable[int]] = ..., rotation_rate_delta_counts: _Optional[_Iterable[int]] = ..., gap_mask: _Optional[bytes] = ..., clock_uncertainty_ns: _Optional[int] = ..., padding: _Optional[bytes] = ...) -> None: ...

class SealedBatch(_message.Message):
    __slots__ = ("grant_id", "sequence", "nonce", "ciphertext")
    GRANT_ID_FIELD_NUMBER: _ClassVar[int]
    SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    NONCE_FIELD_NUMBER: _ClassVar[int]
    CIPHERTEXT_FIELD_NUMBER: _ClassVar[int]
    grant_id: bytes
    sequence: int
    nonce: bytes
    ciphertext: bytes
    def __init__(self, grant_id: _Optional[bytes] = ..., sequence: _Optional[int] = ..., nonce: _Optional[bytes] = ..., ciphertext: _Optional[bytes] = ...) -> None: ...
