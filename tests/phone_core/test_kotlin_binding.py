"""The Kotlin binding (``phone_core/kotlin``: JNA over the core's C ABI) built and tested on the JVM with Maven:
its JUnit tests create a sender, push samples and receive the match callback from the Python vehicle."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest

from .conftest import CRATE, cargo_shared_library

pytestmark = pytest.mark.slow


def test_the_kotlin_binding_passes_its_jvm_tests_against_the_python_vehicle(cargo) -> None:
    if shutil.which("mvn") is None or shutil.which("java") is None:
        pytest.skip("Maven or Java is not installed: the Kotlin binding cannot be built here")
    library = cargo_shared_library(("ffi",))
    command = ["mvn", "--batch-mode", "--quiet", "test", f"-Drendezvous.native.dir={library.parent}",
               f"-Drendezvous.python={sys.executable}", f"-Drendezvous.repo={CRATE.parent}"]
    run = subprocess.run(command, cwd=CRATE / "kotlin", capture_output=True, text=True, timeout=900,
                         env={**os.environ, "MAVEN_OPTS": os.environ.get("MAVEN_OPTS", "-Xmx1g")})
    assert run.returncode == 0, f"mvn test failed:\n{run.stdout[-6000:]}\n{run.stderr[-3000:]}"
