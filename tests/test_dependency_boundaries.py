"""The SDKs pull only what DESIGN.md allows them ("The house")."""

import json
import os
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement

REPO = Path(__file__).resolve().parents[1]

FORBIDDEN = {
    "rendezvous-phone-sdk": {"torch", "opencv-python", "opencv-python-headless", "opencv-contrib-python", "onnxruntime"},
    "rendezvous-vehicle-sdk": {"torch"},
}


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _requirement_closure(distribution: str) -> set[str]:
    """Every distribution that installing ``distribution`` pulls, by the installed metadata."""
    seen: set[str] = set()
    pending = [distribution]
    while pending:
        name = _canonical(pending.pop())
        if name in seen:
            continue
        seen.add(name)
        for text in metadata.requires(name) or []:
            requirement = Requirement(text)
            if requirement.marker is None or requirement.marker.evaluate({"extra": ""}):
                pending.append(requirement.name)
    return seen - {_canonical(distribution)}


@pytest.mark.parametrize("distribution", sorted(FORBIDDEN))
def test_installed_sdk_metadata_requires_nothing_forbidden(distribution: str) -> None:
    closure = _requirement_closure(distribution)
    assert "rendezvous-shared-proto" in closure
    pulled = {_canonical(name) for name in FORBIDDEN[distribution]} & closure
    assert not pulled, f"{distribution} pulls {sorted(pulled)}"


def test_the_phone_sdk_does_not_import_the_vision_or_ml_stack() -> None:
    code = (
        "import sys, phone_sdk, pkgutil, importlib\n"
        "for m in pkgutil.walk_packages(phone_sdk.__path__, 'phone_sdk.'):\n"
        "    if not m.name.endswith('__main__'): importlib.import_module(m.name)\n"
        "print(sorted(n for n in ('torch', 'cv2', 'onnxruntime') if n in sys.modules))"
    )
    output = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert output.strip() == "[]"


@pytest.mark.slow
def test_pip_install_of_the_phone_sdk_into_a_new_environment_pulls_no_vision_or_ml_stack(tmp_path: Path) -> None:
    """What `pip install ./shared_proto ./phone_sdk` would install in a fresh virtual environment."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    report = tmp_path / "report.json"
    env = dict(os.environ, PIP_DISABLE_PIP_VERSION_CHECK="1")
    subprocess.run(
        [str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", "--dry-run", "--report", str(report),
         str(REPO / "shared_proto"), str(REPO / "phone_sdk")],
        check=True,
        env=env,
        timeout=600,
    )
    installed = {_canonical(item["metadata"]["name"]) for item in json.loads(report.read_text())["install"]}
    assert "rendezvous-phone-sdk" in installed and "eclipse-zenoh" in installed
    forbidden = {_canonical(name) for name in FORBIDDEN["rendezvous-phone-sdk"]}
    assert not installed & forbidden, sorted(installed & forbidden)
    assert not any(name.startswith(("nvidia-", "opencv")) for name in installed)
