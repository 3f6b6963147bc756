import json

from phone_sdk.zenoh_config import session_config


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
