"""The one Zenoh session config of both SDKs, their tests and benchmarks.

It applies what ../shared/notes/zenoh.md measured on these machines: no multicast scouting (explicit
endpoints), a 2 s link lease so a vanished peer is noticed within about 2 s (default 10 s), and a 1 s
open timeout, without which ``close()`` can wait 10 s on a half-open link (eclipse-zenoh/zenoh#2675).
Both SDKs' options carry the same six session fields (:class:`SessionOptions`) and build their config with
:func:`config_of`.

Two limits guard memory against a hostile peer. Zenoh reassembles a message sent in fragments up to
``transport/link/rx/max_message_size`` bytes (1 GiB by default), so one put can make the receiving process
allocate that much; here both directions stop at ``max_message_bytes`` (1 MiB): the receiving side drops
bigger messages while reassembling them, and an egress ``low_pass_filter`` keeps this session from
sending any. Messages above the protocol's 64 KiB (``shared_proto.contract.MAX_MESSAGE_BYTES``) but
within 1 MiB still reach the SDKs, which count them as ``oversized``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

import zenoh

MAX_ZENOH_MESSAGE_BYTES = 1 << 20
"""Bytes: the largest message a session sends or reassembles (1 MiB, 16 times the protocol's limit)."""

DEFAULT_LISTEN_ENDPOINTS: dict[str, list[str]] = {
    "peer": ["tcp/127.0.0.1:0"],
    "router": ["tcp/127.0.0.1:7447"],
    "client": [],
}
"""Listen endpoints by mode when neither ``listen`` nor a config file says: loopback only. Zenoh 1.x's
own defaults listen on every interface (``tcp/[::]:0`` for a peer, ``tcp/[::]:7447`` for a router)."""


def session_config(
    *,
    mode: str | None = "peer",
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    lease_ms: int = 2000,
    multicast_scouting: bool = False,
    config_file: Path | None = None,
    max_message_bytes: int = MAX_ZENOH_MESSAGE_BYTES,
) -> zenoh.Config:
    """A Zenoh config with the project's settings over ``config_file`` (if any).

    Args:
        mode: ``peer``, ``client`` or ``router``; ``None`` keeps the file's mode (``peer`` without a file).
        listen: endpoints to listen on, e.g. ``tcp/127.0.0.1:7447``; without them and without a file, a
            peer listens on ``tcp/127.0.0.1:0`` (loopback, a free port) instead of Zenoh's default
            ``tcp/[::]:0`` (every interface), a router on ``tcp/127.0.0.1:7447`` and a client on nothing.
        connect: endpoints to connect to.
        lease_ms: link lease in milliseconds.
        multicast_scouting: whether to discover peers by multicast.
        config_file: a JSON5 Zenoh config file (TLS, ACLs, routers) to start from; its listen endpoints
            are kept unless ``listen`` is given, and its ``low_pass_filter`` rules are kept.
        max_message_bytes: bytes; larger messages are neither sent (egress low-pass filter on payload
            plus attachment) nor reassembled when received (``transport/link/rx/max_message_size``).
    """
    config = zenoh.Config.from_file(str(config_file)) if config_file else zenoh.Config()
    if mode is not None or config_file is None:
        config.insert_json5("mode", json.dumps(mode or "peer"))
    if listen:
        config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    elif config_file is None:
        config.insert_json5("listen/endpoints", json.dumps(DEFAULT_LISTEN_ENDPOINTS[mode or "peer"]))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    config.insert_json5("scouting/multicast/enabled", json.dumps(multicast_scouting))
    config.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
    config.insert_json5("transport/unicast/open_timeout", "1000")
    _limit_message_size(config, int(max_message_bytes))
    return config


class SessionOptions(Protocol):
    """The session fields of ``PhoneSenderOptions`` and ``VehicleReceiverOptions`` (see :func:`session_config`)."""

    mode: str | None
    connect_endpoints: tuple[str, ...]
    listen_endpoints: tuple[str, ...]
    zenoh_config_file: Path | None
    multicast_scouting: bool
    lease_ms: int


def config_of(options: SessionOptions) -> zenoh.Config:
    """:func:`session_config` of an SDK's options."""
    return session_config(mode=options.mode, listen=options.listen_endpoints, connect=options.connect_endpoints,
                          lease_ms=options.lease_ms, multicast_scouting=options.multicast_scouting,
                          config_file=options.zenoh_config_file)


def _limit_message_size(config: zenoh.Config, max_message_bytes: int) -> None:
    """Drop received messages over ``max_message_bytes`` while reassembling them, and never send one."""
    config.insert_json5("transport/link/rx/max_message_size", str(max_message_bytes))
    size_filter = {
        "flows": ["egress"],
        "messages": ["put", "delete", "query", "reply"],
        "key_exprs": ["**"],
        "size_limit": max_message_bytes,
    }
    filters = json.loads(config.get_json("low_pass_filter")) + [size_filter]
    config.insert_json5("low_pass_filter", json.dumps(filters))
