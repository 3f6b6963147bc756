"""A durable record of the grants the receiver deleted, so a grant once deleted (revoked by the rider,
expired, rendezvous complete) is never accepted again, not even after the vehicle restarts.

The file is JSON lines, UTF-8, mode 0600. Its first line is the header ``{"format":
"rendezvous-tombstones/1"}``; every later line is one tombstone::

    {"ride_tag": "<32 hex>", "grant_hex": "<32 hex>", "reason": "revoked", "not_after_utc_ns": 1780000000000000000}

Lines are only ever appended (each one flushed and fsynced before :meth:`TombstoneStore.add`
returns), and a later line about a grant supersedes an earlier one. A line that does not parse (the
torn last line of a crash, garbage) is skipped and counted. :meth:`TombstoneStore.compact` rewrites
the file atomically without the tombstones that are no longer needed.

The file holds no ride id: a tombstone names its ride by an opaque tag only.
"""

from __future__ import annotations

import io
import json
import os
import re
import stat
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from types import TracebackType

from shared_proto.contract import CLOCK_TOLERANCE_NS

FORMAT = "rendezvous-tombstones/1"
DEFAULT_MAX_ENTRIES = 100_000
# The horizon ReceiverCore.enforce_retention forgets its in-memory tombstones at: past it, a replayed
# grant is refused as expired by the clock check alone.
DEFAULT_MARGIN_NS = 2 * CLOCK_TOLERANCE_NS

_HEX32 = re.compile(r"[0-9a-f]{32}")
_REASON = re.compile(r"[a-z][a-z_]{0,63}")
_FIELDS = frozenset({"ride_tag", "grant_hex", "reason", "not_after_utc_ns"})


class TombstoneStoreError(ValueError):
    """The tombstone file cannot be used: not a tombstone file, a directory, unreadable, or closed."""


@dataclass(frozen=True)
class Tombstone:
    """One deleted grant.

    ``ride_tag``: 32 lowercase hex characters, an opaque per-ride tag (never the ride id itself).
    ``grant_hex``: the grant id, 32 lowercase hex characters. ``reason``: why it was deleted
    (``"revoked"``, ``"expired"``, ``"rendezvous_complete"``, ...: lowercase letters and ``_``).
    ``not_after_utc_ns``: the grant's end of validity, UTC ns; once it lies more than a margin in the
    past the tombstone may be forgotten, since the grant would be refused as expired anyway.
    Raises ValueError for a field outside those forms.
    """

    ride_tag: str
    grant_hex: str
    reason: str
    not_after_utc_ns: int

    @property
    def key(self) -> tuple[str, str]:
        """What a tombstone is kept under: (ride tag, grant id). Grant ids are the phones' choice, so one
        ride's tombstone must never stand for, or overwrite, another ride's under the same id."""
        return (self.ride_tag, self.grant_hex)

    def __post_init__(self) -> None:
        for name in ("ride_tag", "grant_hex"):
            value = getattr(self, name)
            if not isinstance(value, str) or not _HEX32.fullmatch(value):
                raise ValueError(f"{name} must be 32 lowercase hex characters, got {value!r}")
        if not isinstance(self.reason, str) or not _REASON.fullmatch(self.reason):
            raise ValueError(f"reason must be 1-64 lowercase letters or '_', got {self.reason!r}")
        if type(self.not_after_utc_ns) is not int:
            raise ValueError(f"not_after_utc_ns must be an int, got {self.not_after_utc_ns!r}")


def _line(record: dict[str, object]) -> bytes:
    return (json.dumps(record) + "\n").encode("utf-8")


def _parse_tombstone(line: bytes) -> Tombstone | None:
    """The tombstone on one line (without its newline), or None if the line is not one."""
    try:
        record = json.loads(line.decode("utf-8"))
    except (ValueError, RecursionError):  # JSONDecodeError and UnicodeDecodeError are ValueErrors
        return None
    if not isinstance(record, dict) or record.keys() != _FIELDS:
        return None
    try:
        return Tombstone(**record)
    except ValueError:
        return None


def _fsync_dir(directory: Path) -> None:
    fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _make_parents(directory: Path) -> None:
    """Create the missing directories of ``directory``, each mode 0700, each entry made durable."""
    missing = []
    while not directory.exists():
        missing.append(directory)
        directory = directory.parent
    for created in reversed(missing):
        created.mkdir(mode=0o700, exist_ok=True)
        _fsync_dir(created.parent)


class TombstoneStore:
    """The receiver's tombstones, in memory and in an append-only file (see the module docstring).

    At most ``max_entries`` tombstones are held. :meth:`add` of a new grant to a full store first
    drops the tombstones past ``not_after_utc_ns + margin_ns`` (``clock`` gives now, UTC ns) and, if
    that frees no room, keeps the ``max_entries`` tombstones that end latest: the one with the
    earliest ``not_after_utc_ns`` is evicted (counted in ``evicted``), possibly the one just added.
    That is the least harmful one to lose: its grant is the first that the clock check alone refuses
    as expired, so a replay of it could be accepted again only during the shortest window of all.
    Reopening applies the same rule, so a restart keeps the same tombstones. Size ``max_entries``
    well above the grants deleted within one grant validity, so that eviction never happens in
    practice; ``evicted`` above zero says it did.

    ``skipped_lines`` counts the lines of the file that did not parse when it was opened. Every
    method is thread-safe (one lock). At most one store, in any process, may use a file at a time:
    nothing locks the file against a second one.
    """

    def __init__(
        self,
        path: Path,
        *,
        max_entries: int = DEFAULT_MAX_ENTRIES,
        margin_ns: int = DEFAULT_MARGIN_NS,
        clock: Callable[[], int] = time.time_ns,
    ) -> None:
        if max_entries < 1:
            raise ValueError(f"max_entries must be at least 1, got {max_entries}")
        if margin_ns < 0:
            raise ValueError(f"margin_ns must not be negative, got {margin_ns}")
        self.path = Path(path)
        self.max_entries = max_entries
        self.margin_ns = margin_ns
        self._clock = clock
        self._lock = threading.Lock()
        self._entries: dict[tuple[str, str], Tombstone] = {}
        # Lines after the header, parsed or not: the file is rewritten once they far outnumber the entries.
        self._file_lines = 0
        self.skipped_lines = 0
        self.evicted = 0
        self._file: io.FileIO | None = None  # the append handle, None until the file is open
        self._load()
        while len(self._entries) > max_entries:  # evicted before a restart, or a smaller bound now
            self._evict_earliest()

    @classmethod
    def open(
        cls,
        path: Path,
        *,
        max_entries: int = DEFAULT_MAX_ENTRIES,
        margin_ns: int = DEFAULT_MARGIN_NS,
        clock: Callable[[], int] = time.time_ns,
    ) -> TombstoneStore:
        """Open the tombstone file at ``path``, creating it (and its missing parent directories) if absent.

        A missing or empty file becomes an empty store. Raises :class:`TombstoneStoreError` if ``path``
        is a directory or not a regular file, cannot be read or written, or does not start with the header.

        ``max_entries``: the bound on the tombstones held. ``margin_ns``: how long past its grant's
        ``not_after_utc_ns`` a tombstone is kept when a full store makes room (default: the horizon
        the receiver core uses, twice its default clock tolerance). ``clock``: now, UTC ns, read only
        when a full store makes room.
        """
        return cls(path, max_entries=max_entries, margin_ns=margin_ns, clock=clock)

    def _load(self) -> None:
        path = self.path
        try:
            try:
                mode = os.stat(path).st_mode
            except FileNotFoundError:
                mode = None
            if mode is not None and stat.S_ISDIR(mode):
                raise TombstoneStoreError(f"{path} is a directory, not a tombstone file.")
            if mode is not None and not stat.S_ISREG(mode):
                raise TombstoneStoreError(f"{path} is not a regular file, so it cannot be a tombstone file.")
            for stale in path.parent.glob(f".{path.name}.*.tmp"):  # left by a crash during a rewrite
                stale.unlink(missing_ok=True)
            data = b"" if mode is None else path.read_bytes()
            if not data:
                _make_parents(path.parent)
                self._rewrite()
                return
            self._parse(data)
            handle = open(path, "ab", buffering=0)
            try:
                if not data.endswith(b"\n"):  # a torn last line: end it, so the next one starts on its own
                    handle.write(b"\n")
                    os.fsync(handle.fileno())
            except OSError:
                handle.close()
                raise
            self._file = handle
        except OSError as error:
            reason = error.strerror or error
            raise TombstoneStoreError(f"{path} cannot be used as a tombstone file ({reason}).") from error

    def _parse(self, data: bytes) -> None:
        lines = data.split(b"\n")
        if lines[-1] == b"":
            lines.pop()
        try:
            header = json.loads(lines[0].decode("utf-8"))
        except (ValueError, RecursionError):
            header = None
        if not isinstance(header, dict) or header.get("format") != FORMAT:
            expected = json.dumps({"format": FORMAT})
            raise TombstoneStoreError(f"{self.path} is not a tombstone file: its first line is not {expected}.")
        for line in lines[1:]:
            tombstone = _parse_tombstone(line)
            if tombstone is None:
                self.skipped_lines += 1
            else:
                self._entries.pop(tombstone.key, None)  # the latest line about a grant wins
                self._entries[tombstone.key] = tombstone
        self._file_lines = len(lines) - 1

    def _rewrite(self) -> None:
        """Replace the file by the header and the entries held, atomically, and append to the new one."""
        directory = self.path.parent
        fd, temp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=directory)  # mode 0600
        try:
            with os.fdopen(fd, "wb") as handle:
                handle.write(_line({"format": FORMAT}))
                handle.writelines(_line(asdict(tombstone)) for tombstone in self._entries.values())
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(temp, self.path)
        except BaseException:
            Path(temp).unlink(missing_ok=True)
            raise
        if self._file is not None:
            self._file.close()  # it holds the replaced file: if reopening fails, the store is closed
        self._file = open(self.path, "ab", buffering=0)
        self._file_lines = len(self._entries)
        _fsync_dir(directory)

    def _writable(self) -> io.FileIO:
        if self._file is None or self._file.closed:
            raise TombstoneStoreError(f"the tombstone store of {self.path} is closed.")
        return self._file

    def _drop_expired(self, now_utc_ns: int, margin_ns: int) -> int:
        expired = [key for key, entry in self._entries.items() if entry.not_after_utc_ns + margin_ns < now_utc_ns]
        for key in expired:
            del self._entries[key]
        return len(expired)

    def _evict_earliest(self) -> None:
        earliest = min(self._entries.values(), key=lambda entry: entry.not_after_utc_ns)
        del self._entries[earliest.key]
        self.evicted += 1

    # -- queries -------------------------------------------------------------------------------
    def entries(self) -> list[Tombstone]:
        """The tombstones held (the latest one per grant), in the order they were last written."""
        with self._lock:
            return list(self._entries.values())

    def get(self, ride_tag: str, grant_hex: str) -> Tombstone | None:
        """The tombstone of ``grant_hex`` on the ride of ``ride_tag``, or None."""
        with self._lock:
            return self._entries.get((ride_tag, grant_hex))

    def __contains__(self, key: object) -> bool:
        """Whether a (ride tag, grant hex) pair is held."""
        with self._lock:
            return key in self._entries

    # -- changes -------------------------------------------------------------------------------
    def add(self, tombstone: Tombstone) -> None:
        """Record ``tombstone``; durable (written and fsynced) when this returns.

        Idempotent: a tombstone equal to the one held for its grant writes nothing. A different one
        (another reason) is appended and supersedes it. Raises OSError if the write fails; the file
        then ends where it ended before.
        """
        with self._lock:
            self._writable()
            held = self._entries.get(tombstone.key)
            if held == tombstone:
                return
            full = held is None and len(self._entries) >= self.max_entries
            if full and self._drop_expired(self._clock(), self.margin_ns):
                self._rewrite()
            file = self._writable()
            fd = file.fileno()
            size = os.fstat(fd).st_size
            try:
                data = memoryview(_line(asdict(tombstone)))
                while data:
                    data = data[file.write(data) :]
                os.fsync(fd)
            except OSError:
                os.ftruncate(fd, size)  # no partial line left for the next one to run into
                raise
            self._entries.pop(tombstone.key, None)
            self._entries[tombstone.key] = tombstone
            self._file_lines += 1
            if len(self._entries) > self.max_entries:
                self._evict_earliest()
            if self._file_lines > 2 * self.max_entries:  # superseded and evicted lines: reclaim them
                self._rewrite()

    def compact(self, now_utc_ns: int, margin_ns: int) -> int:
        """Drop the tombstones with ``not_after_utc_ns + margin_ns < now_utc_ns`` (UTC ns) and rewrite
        the file atomically (temp file in the same directory, fsync, ``os.replace``, directory fsync).

        The file is rewritten only when that changes it (something dropped, or superseded, evicted or
        unparsable lines to reclaim). Returns how many tombstones were dropped.
        """
        if margin_ns < 0:
            raise ValueError(f"margin_ns must not be negative, got {margin_ns}")
        with self._lock:
            self._writable()
            dropped = self._drop_expired(now_utc_ns, margin_ns)
            if dropped or self._file_lines != len(self._entries):
                self._rewrite()
            return dropped

    def close(self) -> None:
        """Close the file (idempotent); the store can still be read, no longer changed."""
        with self._lock:
            if self._file is not None:
                self._file.close()

    def __enter__(self) -> TombstoneStore:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.close()
