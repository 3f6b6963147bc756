"""The C header (``phone_core/include/rendezvous_phone_core.h``, what Swift and C callers read) against ``src/ffi.rs``:
a C program compiled from the header with warnings as errors lays out every struct as Rust does
(``examples/ffi_layout.rs``), and calls into the library with the header's signatures (a ride key, a sender
refused with the core's reason, NULL handles refused)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from .conftest import CRATE, cargo_example, cargo_shared_library

C_PROGRAM = Path(__file__).with_name("c_abi.c")


@pytest.mark.slow
def test_the_header_matches_the_rust_abi_and_links(cargo, tmp_path) -> None:
    compiler = shutil.which("cc")
    if compiler is None:
        pytest.skip("no C compiler (cc): the header cannot be compiled here")
    library = cargo_shared_library(("ffi",))
    rust_layouts = json.loads(subprocess.run([str(cargo_example("ffi_layout", features=("ffi",)))], capture_output=True,
                                             text=True, check=True).stdout)
    program = tmp_path / "c_abi"
    subprocess.run([compiler, "-std=c11", "-Wall", "-Wextra", "-Werror", "-pedantic", f"-I{CRATE / 'include'}", str(C_PROGRAM),
                    f"-L{library.parent}", "-lrendezvous_phone_core", f"-Wl,-rpath,{library.parent}", "-o", str(program)],
                   check=True, capture_output=True, text=True)
    seen = json.loads(subprocess.run([str(program)], capture_output=True, text=True, check=True, timeout=60).stdout)
    assert seen["layouts"] == rust_layouts
    assert seen["ride_key"] == 0
    assert not seen["started"] and seen["start_error"].startswith("vehicle key"), seen["start_error"]
    assert (seen["null_stats"], seen["null_rejection_count"], seen["null_close"]) == (-1, -1, 0)
