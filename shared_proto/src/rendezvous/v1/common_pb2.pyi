from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class ImuField(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    IMU_FIELD_UNSPECIFIED: _ClassVar[ImuField]
    IMU_FIELD_ACCELERATION: _ClassVar[ImuField]
    IMU_FIELD_ROTATION_RATE: _ClassVar[ImuField]
IMU_FIELD_UNSPECIFIED: ImuField
IMU_FIELD_ACCELERATION: ImuField
IMU_FIELD_ROTATION_RATE: ImuField

class Box(_message.Message):
    __slots__ = ("x_px", "y_px", "width_px", "height_px")
    X_PX_FIELD_NUMBER: _ClassVar[int]
    Y_PX_FIELD_NUMBER: _ClassVar[int]
    WIDTH_PX_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_PX_FIELD_NUMBER: _ClassVar[int]
    x_px: float
    y_px: float
    width_px: float
    height_px: float
    def __init__(self, x_px: _Optional[float] = ..., y_px: _Optional[float] = ..., width_px: _Optional[float] = ..., height_px: _Optional[float] = ...) -> None: ...

class VehiclePublicKey(_message.Message):
    __slots__ = ("vehicle_id", "encryption_key_x25519", "signing_key_ed25519")
    VEHICLE_ID_FIELD_NUMBER: _ClassVar[int]
    ENCRYPTION_KEY_X25519_FIELD_NUMBER: _ClassVar[int]
    SIGNING_KEY_ED25519_FIELD_NUMBER: _ClassVar[int]
    vehicle_id: str
    encryption_key_x25519: bytes
    signing_key_ed25519: bytes
    def __init__(self, vehicle_id: _Optional[str] = ..., encryption_key_x25519: _Optional[bytes] = ..., signing_key_ed25519: _Optional[bytes] = ...) -> None: ...

class Sealed(_message.Message):
    __slots__ = ("nonce", "ciphertext")
    NONCE_FIELD_NUMBER: _ClassVar[int]
    CIPHERTEXT_FIELD_NUMBER: _ClassVar[int]
    nonce: bytes
    ciphertext: bytes
    def __init__(self, nonce: _Optional[bytes] = ..., ciphertext: _Optional[bytes] = ...) -> None: ...
