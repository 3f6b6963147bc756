"""The rides a running vehicle follows, from a file its booking agent rewrites.

A dashcam service runs for a whole shift while rides are booked and finished, so the rides cannot be fixed
when it starts. The booking side writes the vehicle's current rides to a text file, one ride id per line
(blank lines and ``#`` comments ignored), replacing it whole (write a temporary file, then rename); the
live command polls it and follows what was added and unfollows what was removed.

Once the vehicle runs, a file that cannot be read, or a line that is not a ride id, never stops it: a
failed read keeps the rides as they were, a bad line is reported and skipped, and the other lines still
count. At start, a file that cannot be read is an error (:meth:`RidesFile.first_poll`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from shared_proto.keys import InvalidKeyIdError, check_id


class RidesFileError(ValueError):
    """The rides file could not be read when the vehicle started."""


@dataclass(frozen=True)
class RidesChange:
    """What one poll found.

    Attributes:
        added: ride ids to start following, in file order.
        removed: ride ids to stop following, sorted.
        invalid_lines: lines that are not ride ids (1-128 characters of ``[A-Za-z0-9_-]``), as written.
        error: why the file could not be read (the rides are left as they were), else None.
    """

    added: tuple[str, ...] = ()
    removed: tuple[str, ...] = ()
    invalid_lines: tuple[str, ...] = ()
    error: str | None = None


def parse_rides(text: str) -> tuple[list[str], list[str]]:
    """Ride ids (first occurrence order, no repeats) and invalid lines of a rides file's text."""
    rides: list[str] = []
    invalid: list[str] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        try:
            ride_id = check_id(line, "ride id")
        except InvalidKeyIdError:
            invalid.append(line)
            continue
        if ride_id not in rides:
            rides.append(ride_id)
    return rides, invalid


@dataclass
class RidesFile:
    """Polls a rides file; :meth:`poll` says what changed since the last poll that read it."""

    path: Path
    rides: list[str] = field(default_factory=list)
    _stamp: tuple[int, int, int] | None = field(default=None, init=False, repr=False)
    _last_error: str | None = field(default=None, init=False, repr=False)

    def poll(self) -> RidesChange | None:
        """Re-read the file if it changed (modification time, size or inode); None when nothing changed.

        A read error is reported once per distinct error (None while it persists unchanged).
        """
        try:
            status = os.stat(self.path)
            stamp = (status.st_mtime_ns, status.st_size, status.st_ino)
            if stamp == self._stamp:
                return None
            text = self.path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            reason = "not UTF-8 text" if isinstance(error, UnicodeDecodeError) else error.strerror or error
            message = f"cannot read rides file {self.path}: {reason}"
            if message == self._last_error:
                return None
            self._last_error, self._stamp = message, None
            return RidesChange(error=message)
        self._last_error, self._stamp = None, stamp
        rides, invalid = parse_rides(text)
        added = tuple(r for r in rides if r not in self.rides)
        removed = tuple(sorted(set(self.rides) - set(rides)))
        self.rides = rides
        if not (added or removed or invalid):
            return None
        return RidesChange(added, removed, tuple(invalid))

    def first_poll(self) -> RidesChange | None:
        """The first :meth:`poll`, which must read the file: raise :class:`RidesFileError` if it cannot."""
        change = self.poll()
        if change is not None and change.error is not None:
            raise RidesFileError(change.error)
        return change
