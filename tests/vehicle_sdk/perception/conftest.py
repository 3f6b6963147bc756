"""Synthetic footage with known motion, and the real clips (read in place from ../shared/data)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

REAL_VIDEO = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "real_video" / "intel_sample_videos"


def texture(height: int, width: int, seed: int, sigma: float = 1.5) -> np.ndarray:
    """uint8 [H, W, 3] smooth random colour texture (DIS needs texture to measure flow)."""
    noise = np.random.default_rng(seed).uniform(0, 255, (height, width, 3)).astype(np.float32)
    return cv2.GaussianBlur(noise, (0, 0), sigma).clip(0, 255).astype(np.uint8)


def moving_block_frames(
    count: int, size_px: tuple[int, int] = (691, 389), start_xy: tuple[int, int] = (200, 120),
    block_px: tuple[int, int] = (60, 150), velocity_px: tuple[int, int] = (3, 1),
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Frames of a textured block (a stand-in person) sliding at a constant integer velocity over a
    still textured background, and the block's box [x0, y0, x1, y1] in each frame."""
    width, height = size_px
    background = texture(height, width, seed=1, sigma=2.0)
    block = texture(block_px[1], block_px[0], seed=2, sigma=1.5)
    frames, boxes = [], []
    for i in range(count):
        x, y = start_xy[0] + velocity_px[0] * i, start_xy[1] + velocity_px[1] * i
        image = background.copy()
        image[y : y + block_px[1], x : x + block_px[0]] = block
        frames.append(image)
        boxes.append(np.array([x, y, x + block_px[0], y + block_px[1]], np.float32))
    return frames, boxes


@pytest.fixture
def real_clip() -> Path:
    path = REAL_VIDEO / "face-demographics-walking.gif"
    if not path.is_file():
        pytest.skip("needs ../shared/data/real_video beside the checkout")
    return path
