"""Private key files of every party — a vehicle, the booking service, a rider's ride key: one way to
write and read them.

A key file is one JSON object with a ``"format"`` field and raw keys as unpadded base64url. It is
created with mode 0600 and never replaced unless asked (a replaced file is set to 0600 too, whatever
its mode was); reading refuses anything but a regular file, and a file that group or others may read,
write or execute, as ssh does for its private keys. Every error is a :class:`KeyFileError` whose one
sentence names the path.
"""

from __future__ import annotations

import base64
import binascii
import json
import os
import shlex
import stat
from pathlib import Path


class KeyFileError(ValueError):
    """A key file cannot be written, or is missing, unreadable, open to others or not of its format."""


def b64(raw: bytes) -> str:
    """Unpadded base64url text of ``raw``."""
    return base64.urlsafe_b64encode(raw).rstrip(b"=").decode("ascii")


def unb64(text: str) -> bytes:
    """The bytes of :func:`b64`'s text (padded or not); ``ValueError`` for anything else."""
    try:
        return base64.b64decode(text + "=" * (-len(text) % 4), altchars=b"-_", validate=True)
    except binascii.Error as error:
        raise ValueError(f"not base64url: {error}") from error


def write_key_file(path: Path, document: dict, *, overwrite: bool = False) -> None:
    """Write ``document`` as the key file ``path`` with mode 0600 (refuses to replace one unless ``overwrite``)."""
    flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if overwrite else os.O_EXCL)
    try:
        descriptor = os.open(path, flags, 0o600)
    except FileExistsError as error:
        raise KeyFileError(f"{path} exists; it is not replaced unless asked") from error
    except OSError as error:
        raise KeyFileError(f"cannot write key file {path}: {error.strerror or error}") from error
    with os.fdopen(descriptor, "w", encoding="utf-8") as handle:
        os.fchmod(descriptor, 0o600)
        handle.write(json.dumps(document, indent=2) + "\n")


def read_key_file(path: Path, file_format: str, *, allow_insecure_permissions: bool = False) -> dict:
    """The JSON object of the key file ``path``, whose ``"format"`` must be ``file_format``."""
    text = _read_text(Path(path), allow_insecure_permissions)
    if not text.strip():
        raise KeyFileError(f"key file {path} is empty")
    try:
        document = json.loads(text)
    except ValueError as error:
        raise KeyFileError(f"key file {path}: not JSON, or cut short ({error})") from error
    if not isinstance(document, dict) or document.get("format") != file_format:
        raise KeyFileError(f"key file {path}: not a {file_format} key file")
    return document


def _read_text(path: Path, allow_insecure_permissions: bool) -> str:
    try:
        # O_NONBLOCK: a FIFO given as the key file is refused below instead of blocking this open.
        descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        try:
            _check_mode(path, os.fstat(descriptor).st_mode, allow_insecure_permissions)
            with os.fdopen(descriptor, "rb", closefd=False) as handle:
                data = handle.read()
        finally:
            os.close(descriptor)
    except OSError as error:
        raise KeyFileError(f"cannot read key file {path}: {error.strerror or error}") from error
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise KeyFileError(f"key file {path} is not UTF-8 text") from error


def _check_mode(path: Path, mode: int, allow_insecure_permissions: bool) -> None:
    """Refuse anything but a regular file, and one whose mode grants group or others anything (``0o077``)."""
    if not stat.S_ISREG(mode):
        raise KeyFileError(f"key file {path} is not a regular file")
    if mode & 0o077 and not allow_insecure_permissions:
        raise KeyFileError(
            f"key file {path} has mode {stat.S_IMODE(mode):04o}, open to group or others; "
            f"make it private with: chmod 600 {shlex.quote(str(path))}"
        )
