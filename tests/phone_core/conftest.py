"""Shared fixtures of the phone core tests: building the Rust crate's binaries with cargo.

Builds go to ``CARGO_TARGET_DIR`` when it is set, else to ``~/.cache/rendezvous/cargo-target`` (outside the
checkout, so a CI run after the first builds warm: seconds, not the ~8 minutes of a cold Zenoh build).
cargo is taken from ``PATH``, else from rustup's ``~/.cargo/bin``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest

CRATE = Path(__file__).resolve().parents[2] / "phone_core"
TARGET_DIR = Path.home() / ".cache" / "rendezvous" / "cargo-target"


def cargo_executable() -> str | None:
    """The cargo to build with, or None where Rust is not installed."""
    rustup_cargo = Path.home() / ".cargo" / "bin" / "cargo"
    return shutil.which("cargo") or (str(rustup_cargo) if rustup_cargo.exists() else None)


def cargo_environment() -> dict[str, str]:
    """The environment cargo runs in: ``CARGO_TARGET_DIR`` as given, else :data:`TARGET_DIR`."""
    return {**os.environ, "CARGO_TERM_COLOR": "never", "CARGO_TARGET_DIR": os.environ.get("CARGO_TARGET_DIR") or str(TARGET_DIR)}


def _cargo_artifacts(target: list[str], features: tuple[str, ...]) -> list[dict]:
    """``cargo build`` of one target of ``phone_core`` (``CARGO_TARGET_DIR`` honoured): its artifact messages."""
    command = [cargo_executable() or "cargo", "build", "--quiet", "--message-format=json", *target, "-j", "2"]
    if features:
        command += ["--features", ",".join(features)]
    built = subprocess.run(command, cwd=CRATE, capture_output=True, text=True, env=cargo_environment())
    if built.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{built.stderr[-4000:]}")
    messages = [json.loads(line) for line in built.stdout.splitlines()]
    return [message for message in messages if message.get("reason") == "compiler-artifact"]


def cargo_build(binary: str, *, features: tuple[str, ...] = ()) -> Path:
    """Build one binary of ``phone_core`` and return its path."""
    for artifact in _cargo_artifacts(["--bin", binary], features):
        if artifact.get("executable") and artifact["target"]["name"] == binary:
            return Path(artifact["executable"])
    raise RuntimeError(f"cargo built no executable named {binary}")


def cargo_example(example: str, *, features: tuple[str, ...] = ()) -> Path:
    """Build one example of ``phone_core`` (``examples/``) and return its path."""
    for artifact in _cargo_artifacts(["--example", example], features):
        if artifact.get("executable") and artifact["target"]["name"] == example:
            return Path(artifact["executable"])
    raise RuntimeError(f"cargo built no example named {example}")


def cargo_shared_library(features: tuple[str, ...]) -> Path:
    """Build ``phone_core``'s shared library (``librendezvous_phone_core.so``) and return its path."""
    for artifact in _cargo_artifacts(["--lib"], features):
        for filename in artifact.get("filenames", []):
            if filename.endswith((".so", ".dylib")):
                return Path(filename)
    raise RuntimeError("cargo built no shared library")


@pytest.fixture(scope="session")
def cargo() -> None:
    """Skips the test where cargo is not installed (the Rust phone core cannot be built)."""
    if cargo_executable() is None:
        pytest.skip("cargo is not installed: the Rust phone core cannot be built here (https://rustup.rs)")


@pytest.fixture(scope="session")
def phone_core_binary(cargo) -> Callable[..., Path]:
    """``phone_core_binary(name, features=())``: the path of a built ``phone_core`` binary; skips without cargo."""
    built: dict[tuple, Path] = {}

    def get(name: str, features: tuple[str, ...] = ()) -> Path:
        key = (name, features)
        if key not in built:
            built[key] = cargo_build(name, features=features)
        return built[key]

    return get
