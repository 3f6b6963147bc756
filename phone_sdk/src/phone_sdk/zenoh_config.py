"""The one Zenoh session config of both SDKs, their tests and benchmarks.

It applies what ../shared/notes/zenoh.md measured on these machines: no multicast scouting (explicit
endpoints), a 2 s link lease so a vanished peer is noticed within about 2 s (default 10 s), and a 1 s
open timeout, without which ``close()`` can wait 10 s on a half-open link (eclipse-zenoh/zenoh#2675).
The vehicle SDK imports it from here, as it imports the phone SDK's batch codec.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import zenoh


def session_config(
    *,
    mode: str | None = "peer",
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    lease_ms: int = 2000,
    multicast_scouting: bool = False,
    config_file: Path | None = None,
) -> zenoh.Config:
    """A Zenoh config with the project's settings over ``config_file`` (if any).

    Args:
        mode: ``peer``, ``client`` or ``router``; ``None`` keeps the file's mode (``peer`` without a file).
        listen: endpoints to listen on, e.g. ``tcp/127.0.0.1:7447``.
        connect: endpoints to connect to.
        lease_ms: link lease in milliseconds.
        multicast_scouting: whether to discover peers by multicast.
        config_file: a JSON5 Zenoh config file (TLS, ACLs, routers) to start from.
    """
    config = zenoh.Config.from_file(str(config_file)) if config_file else zenoh.Config()
    if mode is not None or config_file is None:
        config.insert_json5("mode", json.dumps(mode or "peer"))
    if listen:
        config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    config.insert_json5("scouting/multicast/enabled", json.dumps(multicast_scouting))
    config.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
    config.insert_json5("transport/unicast/open_timeout", "1000")
    return config
