"""``GrantId``: the 16 random bytes that name one grant, instead of loose bytes and hex strings.

On the wire a grant id is 16 bytes in protobuf fields (``ConsentGrant.grant_id``, ``SealedBatch.grant_id``,
...) and 32 lowercase hex characters in key expressions (``.../imu/{grant_id}``); a :class:`GrantId`
is either, checked once: ``GrantId.from_hex(chunk)``, ``GrantId(raw)``, ``bytes(grant_id)``,
``grant_id.hex()``. Frozen and hashable, so it keys dicts and sets.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from shared_proto.contract import GRANT_ID_BYTES

_HEX = frozenset("0123456789abcdef")


class InvalidGrantIdError(ValueError):
    """Bytes or text that are not a grant id."""


@dataclass(frozen=True, slots=True)
class GrantId:
    """One grant's id: ``value`` is exactly 16 bytes; its key form is 32 lowercase hex characters."""

    value: bytes

    def __post_init__(self) -> None:
        if isinstance(self.value, (bytearray, memoryview)):
            object.__setattr__(self, "value", bytes(self.value))
        if not isinstance(self.value, bytes) or len(self.value) != GRANT_ID_BYTES:
            size = len(self.value) if isinstance(self.value, bytes) else type(self.value).__name__
            raise InvalidGrantIdError(f"grant id must be {GRANT_ID_BYTES} bytes, got {size}")

    @classmethod
    def generate(cls) -> GrantId:
        """A fresh random grant id (every grant gets one, so rides do not link)."""
        return cls(os.urandom(GRANT_ID_BYTES))

    @classmethod
    def from_hex(cls, text: str) -> GrantId:
        """The grant id of a key chunk: exactly 32 lowercase hex characters; :class:`InvalidGrantIdError` otherwise."""
        if not isinstance(text, str) or len(text) != 2 * GRANT_ID_BYTES or not _HEX.issuperset(text):
            raise InvalidGrantIdError(f"a grant id is {2 * GRANT_ID_BYTES} lowercase hex characters, not {text!r}")
        return cls(bytes.fromhex(text))

    @classmethod
    def of(cls, grant_id: GrantId | bytes) -> GrantId:
        """``grant_id`` as a :class:`GrantId` (one already is returned as it is)."""
        return grant_id if isinstance(grant_id, GrantId) else cls(grant_id)

    def hex(self) -> str:
        """The key form: 32 lowercase hex characters."""
        return self.value.hex()

    def __bytes__(self) -> bytes:
        return self.value

    def __str__(self) -> str:
        return self.hex()

    def __repr__(self) -> str:
        return f"GrantId.from_hex({self.hex()!r})"
