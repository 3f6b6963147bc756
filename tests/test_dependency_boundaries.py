"""The SDKs pull only what docs/contracts.md allows them ("The house")."""

import ast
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

VISION_AND_ML = {"torch", "opencv-python", "opencv-python-headless", "opencv-contrib-python", "onnxruntime"}
FORBIDDEN = {
    "rendezvous-shared-proto": VISION_AND_ML | {"rendezvous-phone-sdk", "rendezvous-vehicle-sdk"},
    "rendezvous-phone-sdk": VISION_AND_ML,
    "rendezvous-vehicle-sdk": {"torch", "rendezvous-phone-sdk"},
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
    assert distribution == "rendezvous-shared-proto" or "rendezvous-shared-proto" in closure
    pulled = {_canonical(name) for name in FORBIDDEN[distribution]} & closure
    assert not pulled, f"{distribution} pulls {sorted(pulled)}"


def _imported_by_every_module_of(package: str, watched: tuple[str, ...]) -> list[str]:
    """Which of ``watched`` are in sys.modules after importing every module of ``package`` (a fresh interpreter)."""
    code = (
        f"import sys, {package}, pkgutil, importlib\n"
        f"for m in pkgutil.walk_packages({package}.__path__, '{package}.'):\n"
        "    if not m.name.endswith('__main__'): importlib.import_module(m.name)\n"
        f"print(','.join(sorted(n for n in {watched!r} if n in sys.modules)))"
    )
    output = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    return [name for name in output.strip().split(",") if name]


def test_the_phone_sdk_does_not_import_the_vision_or_ml_stack() -> None:
    assert _imported_by_every_module_of("phone_sdk", ("torch", "cv2", "onnxruntime")) == []


def test_shared_proto_imports_neither_sdk_nor_the_vision_or_ml_stack() -> None:
    watched = ("phone_sdk", "vehicle_sdk", "training", "torch", "cv2", "onnxruntime")
    assert _imported_by_every_module_of("shared_proto", watched) == []


def _imports(path: Path) -> set[str]:
    """Top-level names of every module that a source file imports."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize(("source", "forbidden"), [("vehicle_sdk", {"phone_sdk", "training"}),
                                                    ("shared_proto", {"phone_sdk", "vehicle_sdk", "training"}),
                                                    ("phone_sdk", {"vehicle_sdk", "training"})])
def test_the_arrows_point_one_way(source: str, forbidden: set[str]) -> None:
    """shared_proto <- phone_sdk, shared_proto <- vehicle_sdk <- training: no file imports against them."""
    offending = {str(path.relative_to(REPO)): sorted(_imports(path) & forbidden)
                 for path in (REPO / source / "src").rglob("*.py") if _imports(path) & forbidden}
    assert offending == {}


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
