"""Helpers the suites share: polling with a hang guard, free loopback ports, code blocks of the docs."""

from __future__ import annotations

import re
import socket
import time
from pathlib import Path
from typing import Callable


def wait_until(predicate: Callable[[], object], timeout_s: float = 10.0, interval_s: float = 0.02) -> bool:
    """Poll ``predicate`` until it holds or ``timeout_s`` passed (a hang guard, never a timing); its last value."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval_s)
    return bool(predicate())


def free_port() -> int:
    """A loopback TCP port nobody listens on right now (bound and released)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def doc_python_block(doc: Path, heading: str) -> str:
    """The first ```python block right under ``## {heading}`` of a Markdown page (AssertionError if none)."""
    found = re.search(rf"## {re.escape(heading)}\n\n```python\n(.*?)```", doc.read_text(encoding="utf-8"), re.S)
    assert found, f"{doc.name} has no python block under '## {heading}'"
    return found.group(1)
