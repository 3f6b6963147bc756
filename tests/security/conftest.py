"""Fixtures of the attack suite: keys and a recording made once per session, and per test a fresh ride
(its own ride id, endpoint, tombstones file) whose processes are all ended at teardown."""

from __future__ import annotations

from pathlib import Path

import pytest

from .harness import Processes, World, simulate_recording


@pytest.fixture(scope="session")
def security_keys(tmp_path_factory) -> Path:
    """A folder with the vehicle's key file and the booking service's key file (made by the CLIs once)."""
    return tmp_path_factory.mktemp("security-keys")


@pytest.fixture(scope="session")
def recording(tmp_path_factory) -> Path:
    """An 8 s phone recording (``training.sim scene``): 753 samples, 40 batches once replayed."""
    return simulate_recording(tmp_path_factory.mktemp("security-scene"), seconds=8.0, seed=1)


@pytest.fixture
def world(tmp_path, security_keys, recording) -> World:
    """The ride of one test: a fresh ride id and endpoint; the session's vehicle and booking keys."""
    return World.create(tmp_path / "world", recording, keys_dir=security_keys)


@pytest.fixture
def procs(world):
    """Starts the test's processes; every one of them is ended at teardown, whatever happened."""
    processes = Processes(world)
    try:
        yield processes
    finally:
        processes.close()
