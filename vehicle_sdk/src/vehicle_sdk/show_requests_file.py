"""``requests.jsonl`` of a recording folder: the show requests the vehicle sent while it was recorded.

One JSON object per line (docs/contracts.md, "Recording folder"): ``device`` (the phone's name, as in
``imu/<device>.csv`` and results lines), ``sequence`` (the request's, per grant), ``start_utc_ns`` (when the
rhythm starts, vehicle clock, the clock of ``frames.csv``), ``beats_ms`` (the rhythm: offsets after the start,
the first 0) and ``kind`` (``raise`` or ``shake``). The simulator writes the requests of its standing scenes
here, so offline matching and training can see what the rider was asked; a folder without the file had none.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

FILE_NAME = "requests.jsonl"
KINDS = ("raise", "shake")


class ShowRequestsFormatError(ValueError):
    """A line of ``requests.jsonl`` is not a show request."""


@dataclass(frozen=True)
class RecordedShowRequest:
    """One request as the vehicle sent it (see the module's docstring for the fields)."""

    device: str
    sequence: int
    start_utc_ns: int
    beats_ms: tuple[int, ...]
    kind: str = "raise"

    def __post_init__(self) -> None:
        beats = tuple(int(b) for b in self.beats_ms)
        object.__setattr__(self, "beats_ms", beats)
        if not self.device or self.sequence < 1 or self.kind not in KINDS:
            raise ShowRequestsFormatError(f"not a show request: {self}")
        if not beats or beats[0] != 0 or any(b <= a for a, b in zip(beats, beats[1:])):
            raise ShowRequestsFormatError(f"beats_ms must start at 0 and rise: {list(beats)}")


def write_show_requests(folder: str | Path, requests: list[RecordedShowRequest]) -> Path:
    """Write ``requests`` to ``folder/requests.jsonl``; returns the path."""
    path = Path(folder) / FILE_NAME
    path.write_text("".join(json.dumps({**asdict(r), "beats_ms": list(r.beats_ms)}) + "\n" for r in requests))
    return path


def read_show_requests(folder: str | Path) -> list[RecordedShowRequest]:
    """The requests of a recording folder, in file order ([] without the file).

    Raises:
        ShowRequestsFormatError: a line that is not a request, naming the line.
    """
    path = Path(folder) / FILE_NAME
    if not path.exists():
        return []
    requests = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            fields = json.loads(line)
            requests.append(RecordedShowRequest(str(fields["device"]), int(fields["sequence"]),
                                                int(fields["start_utc_ns"]), tuple(fields["beats_ms"]),
                                                str(fields.get("kind", "raise"))))
        except (ValueError, KeyError, TypeError) as error:
            raise ShowRequestsFormatError(f"{path}:{number}: {error}") from error
    return requests
