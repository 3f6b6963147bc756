"""The crate's own tests (``cargo test`` in ``phone_core/``: every golden vector of ``shared_proto/vectors`` produced
and parsed byte for byte, and the core's stages; ``cargo test --features ffi --test ffi``: the C ABI's show callback
and counters over Zenoh) run with the Python suite, so ``make test`` and CI cover them."""

from __future__ import annotations

import re
import subprocess

import pytest

from .conftest import CRATE, cargo_environment, cargo_executable


def test_cargo_test_passes_every_rust_test_of_the_phone_core(cargo) -> None:
    run = subprocess.run([cargo_executable(), "test", "-j", "2"], cwd=CRATE, capture_output=True, text=True,
                         env=cargo_environment(), timeout=1800)
    assert run.returncode == 0, f"cargo test failed:\n{run.stdout[-6000:]}\n{run.stderr[-3000:]}"
    passed = sum(int(count) for count in re.findall(r"test result: ok\. (\d+) passed", run.stdout))
    assert passed >= 27, f"only {passed} Rust tests ran"


@pytest.mark.slow
def test_the_c_abi_delivers_show_requests_and_counts_refusals(cargo) -> None:
    run = subprocess.run([cargo_executable(), "test", "-j", "2", "--features", "ffi", "--test", "ffi"], cwd=CRATE,
                         capture_output=True, text=True, env=cargo_environment(), timeout=1800)
    assert run.returncode == 0, f"cargo test --features ffi failed:\n{run.stdout[-6000:]}\n{run.stderr[-3000:]}"
    assert "test result: ok. 1 passed" in run.stdout, run.stdout[-2000:]
