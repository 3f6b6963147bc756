import json
import threading

import pytest
import zenoh
from shared_proto.contract import MAX_MESSAGE_BYTES

from shared_proto.zenoh_config import MAX_ZENOH_MESSAGE_BYTES, session_config


def _get(config, key: str):
    return json.loads(config.get_json(key))


def test_the_shared_notes_settings_are_applied() -> None:
    config = session_config(listen=["tcp/127.0.0.1:7450"], connect=["tcp/127.0.0.1:7451"])
    assert _get(config, "mode") == "peer"
    assert _get(config, "listen/endpoints") == ["tcp/127.0.0.1:7450"]
    assert _get(config, "connect/endpoints") == ["tcp/127.0.0.1:7451"]
    assert _get(config, "scouting/multicast/enabled") is False
    assert _get(config, "transport/link/tx/lease") == 2000
    assert _get(config, "transport/unicast/open_timeout") == 1000


def test_a_config_file_keeps_its_mode_unless_one_is_given(tmp_path) -> None:
    path = tmp_path / "router.json5"
    path.write_text('{ mode: "router" }')
    assert _get(session_config(mode=None, config_file=path), "mode") == "router"
    assert _get(session_config(mode="client", config_file=path), "mode") == "client"
    assert _get(session_config(mode=None), "mode") == "peer"


def test_without_listen_endpoints_a_session_listens_on_loopback_only() -> None:
    assert _get(session_config(), "listen/endpoints") == ["tcp/127.0.0.1:0"]
    assert _get(session_config(mode=None), "listen/endpoints") == ["tcp/127.0.0.1:0"]
    assert _get(session_config(mode="router"), "listen/endpoints") == ["tcp/127.0.0.1:7447"]
    assert _get(session_config(mode="client", connect=["tcp/127.0.0.1:7451"]), "listen/endpoints") == []


def test_a_config_file_keeps_its_listen_endpoints_unless_some_are_given(tmp_path) -> None:
    path = tmp_path / "peer.json5"
    path.write_text('{ mode: "peer", listen: { endpoints: ["tcp/192.0.2.1:7447"] } }')
    assert _get(session_config(config_file=path), "listen/endpoints") == ["tcp/192.0.2.1:7447"]
    assert _get(session_config(config_file=path, listen=["tcp/127.0.0.1:7450"]), "listen/endpoints") == [
        "tcp/127.0.0.1:7450"]


def _size_filters(config) -> list[dict]:
    return [f for f in _get(config, "low_pass_filter") if f["key_exprs"] == ["**"]]


def test_messages_are_limited_to_one_mebibyte_on_both_sides() -> None:
    config = session_config()
    assert MAX_ZENOH_MESSAGE_BYTES == 1 << 20 == 16 * MAX_MESSAGE_BYTES
    assert _get(config, "transport/link/rx/max_message_size") == MAX_ZENOH_MESSAGE_BYTES
    [size_filter] = _size_filters(config)
    assert size_filter["flows"] == ["egress"]
    assert set(size_filter["messages"]) == {"put", "delete", "query", "reply"}
    assert size_filter["size_limit"] == MAX_ZENOH_MESSAGE_BYTES
    smaller = session_config(max_message_bytes=200_000)
    assert _get(smaller, "transport/link/rx/max_message_size") == 200_000
    assert [f["size_limit"] for f in _size_filters(smaller)] == [200_000]


def test_a_config_files_low_pass_filters_are_kept(tmp_path) -> None:
    path = tmp_path / "filtered.json5"
    path.write_text('{ low_pass_filter: [ { id: "cam", messages: ["put"], key_exprs: ["cam/**"], size_limit: 10 } ] }')
    filters = _get(session_config(config_file=path), "low_pass_filter")
    assert [(f["id"], f["size_limit"]) for f in filters] == [("cam", 10), (None, MAX_ZENOH_MESSAGE_BYTES)]


ZENOH_DEFAULT_MAX_MESSAGE_BYTES = 1 << 30


@pytest.mark.slow
@pytest.mark.parametrize("receiver_limit, sender_limit", [(MAX_ZENOH_MESSAGE_BYTES, ZENOH_DEFAULT_MAX_MESSAGE_BYTES),
                                                           (ZENOH_DEFAULT_MAX_MESSAGE_BYTES, MAX_ZENOH_MESSAGE_BYTES)],
                         ids=["the receiver drops it", "the sender never sends it"])
def test_a_message_over_the_limit_is_dropped_and_the_link_keeps_working(loopback_endpoint, receiver_limit,
                                                                         sender_limit) -> None:
    """Two real sessions over loopback: 2 MiB is dropped, then 100 kB (over the protocol's 64 KiB, for the SDKs
    to count as oversized) and a small message still arrive, in order, on the same link."""
    sizes: list[int] = []
    last = threading.Event()

    def on_sample(sample: zenoh.Sample) -> None:
        sizes.append(len(sample.payload))
        if sample.payload.to_bytes() == b"last":
            last.set()

    with (zenoh.open(session_config(listen=[loopback_endpoint], max_message_bytes=receiver_limit)) as receiver,
          zenoh.open(session_config(connect=[loopback_endpoint], max_message_bytes=sender_limit)) as sender):
        subscriber = receiver.declare_subscriber("limits/test", on_sample)
        publisher = sender.declare_publisher("limits/test", congestion_control=zenoh.CongestionControl.BLOCK)
        matched = threading.Event()
        listener = publisher.declare_matching_listener(lambda status: status.matching and matched.set())
        if publisher.matching_status.matching:
            matched.set()
        assert matched.wait(10.0)
        for payload in (bytes(2 * MAX_ZENOH_MESSAGE_BYTES), bytes(100_000), b"last"):
            publisher.put(payload)
        assert last.wait(10.0)
        listener.undeclare()
        subscriber.undeclare()
    assert sizes == [100_000, 4]
