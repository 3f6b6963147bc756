"""One tiny simulated recording shared by the simulator's tests (2 people, 3 s)."""

from __future__ import annotations

from pathlib import Path

import pytest

from training.sim.scene import SceneOptions, SceneSummary, simulate_scene

TINY_SCENE = SceneOptions(seed=5, people=3, seconds=3.0, phone_probability=1.0)


@pytest.fixture(scope="session")
def tiny_scene(tmp_path_factory: pytest.TempPathFactory) -> SceneSummary:
    """A 3-second, 3-person scene where everyone carries a phone."""
    return simulate_scene(TINY_SCENE, Path(tmp_path_factory.mktemp("sim")) / "scene")
