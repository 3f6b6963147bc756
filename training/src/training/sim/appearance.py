"""What simulated people and places look like: clothing textures, skin and hair, the background.

Everything is textured (patterned cloth, paved ground, facades), because optical flow and
temporal superpixels need texture to follow; flat-coloured bodies would give the vehicle's flow
nothing to track inside a box.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from training.sim.camera import Camera

TEXTURE_SIZE_PX = (48, 96)
"""(width, height) of a clothing texture patch."""


@dataclass(frozen=True)
class Appearance:
    """One person's look. Textures are uint8 BGR [96, 48, 3]; colours are BGR triples."""

    shirt: np.ndarray
    sleeve: np.ndarray
    trousers: np.ndarray
    skin_bgr: tuple[int, int, int]
    hair_bgr: tuple[int, int, int]
    shoe_bgr: tuple[int, int, int]
    short_sleeves: bool


def _blotches(rng: np.random.Generator, shape: tuple[int, int], scale_px: float) -> np.ndarray:
    noise = rng.standard_normal(shape).astype(np.float32)
    blurred = cv2.GaussianBlur(noise, (0, 0), scale_px)
    return blurred / (blurred.std() + 1e-6)


def cloth_texture(rng: np.random.Generator, base_bgr: np.ndarray) -> np.ndarray:
    """A patterned cloth patch [96, 48, 3] uint8 around ``base_bgr``: stripes, checks or print,
    always with folds (low-frequency shading) and weave noise so flow can lock onto it."""
    width, height = TEXTURE_SIZE_PX
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    accent = rng.uniform(40, 230, 3).astype(np.float32)
    kind = int(rng.integers(4))
    if kind == 0:
        period = rng.uniform(6, 16)
        weight = (np.sin(2 * np.pi * yy / period) > 0).astype(np.float32)
    elif kind == 1:
        period = rng.uniform(6, 14)
        weight = (np.sin(2 * np.pi * xx / period) > 0).astype(np.float32)
    elif kind == 2:
        period = rng.uniform(8, 16)
        weight = ((np.sin(2 * np.pi * xx / period) > 0) ^ (np.sin(2 * np.pi * yy / period) > 0)).astype(np.float32)
    else:
        weight = (_blotches(rng, (height, width), 2.5) > 0.6).astype(np.float32)
    weight *= rng.uniform(0.35, 0.8)
    colour = (1.0 - weight[..., None]) * base_bgr.astype(np.float32) + weight[..., None] * accent
    folds = 1.0 + 0.15 * _blotches(rng, (height, width), 6.0)[..., None]
    weave = rng.normal(0.0, 10.0, (height, width, 1)).astype(np.float32)
    return np.clip(colour * folds + weave, 0, 255).astype(np.uint8)


def random_appearance(rng: np.random.Generator) -> Appearance:
    """A person's clothes, skin and hair."""
    shirt_base = rng.uniform(20, 235, 3)
    trousers_base = rng.choice([rng.uniform(20, 90, 3), rng.uniform(60, 200, 3)])
    shirt = cloth_texture(rng, shirt_base)
    skin_tone = rng.uniform(0.0, 1.0)
    skin = tuple(int(v) for v in np.array([60, 90, 140]) + skin_tone * np.array([120, 110, 90]))
    return Appearance(
        shirt=shirt,
        sleeve=shirt,
        trousers=cloth_texture(rng, trousers_base),
        skin_bgr=skin,  # type: ignore[arg-type]
        hair_bgr=tuple(int(v) for v in rng.uniform(10, 90) * np.array([0.8, 0.9, 1.0])),  # type: ignore[arg-type]
        shoe_bgr=tuple(int(v) for v in rng.uniform(15, 80, 3)),  # type: ignore[arg-type]
        short_sleeves=bool(rng.random() < 0.35),
    )


def _ground_texture(rng: np.random.Generator, size_px: int) -> np.ndarray:
    """Paving: tiles with joints, stains and grain, uint8 [size, size, 3]."""
    shade = np.full((size_px, size_px), rng.uniform(80, 170), np.float32)
    stains = cv2.resize(rng.standard_normal((size_px // 16, size_px // 16), dtype=np.float32), (size_px, size_px),
                        interpolation=cv2.INTER_CUBIC)
    shade *= 1.0 + 0.12 * stains / (stains.std() + 1e-6)
    shade += rng.normal(0.0, 9.0, (size_px, size_px)).astype(np.float32)
    tile = int(rng.integers(8, 18))
    shade[::tile, :] *= 0.6
    shade[:, ::tile] *= 0.6
    tint = rng.uniform(0.9, 1.1, 3).astype(np.float32)
    return np.clip(shade[..., None] * tint, 0, 255).astype(np.uint8)


def render_background(rng: np.random.Generator, camera: Camera) -> np.ndarray:
    """The empty scene seen by ``camera``: sky, a row of facades at 35–60 m, paved ground.

    Returns uint8 BGR [height_px, width_px, 3].
    """
    width, height = camera.width_px, camera.height_px
    ground_extent_m, texture_px = 60.0, 1024
    texture = _ground_texture(rng, texture_px)
    metres_per_px = ground_extent_m / texture_px
    texture_to_world = np.array(
        [[metres_per_px, 0.0, -ground_extent_m / 2.0], [0.0, -metres_per_px, ground_extent_m], [0.0, 0.0, 1.0]]
    )
    rotation = camera.world_to_camera
    translation = -rotation @ camera.position_m
    world_to_image = camera.intrinsics @ np.column_stack([rotation[:, 0], rotation[:, 1], translation])
    ground = cv2.warpPerspective(texture, world_to_image @ texture_to_world, (width, height), flags=cv2.INTER_AREA)
    uu, vv = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    rays = np.stack([uu, vv, np.ones_like(uu)], axis=-1) @ np.linalg.inv(camera.intrinsics).T @ rotation
    down = -rays[..., 2]
    distance = np.where(down > 1e-6, camera.height_m / np.maximum(down, 1e-6) * np.linalg.norm(rays[..., :2], axis=-1), np.inf)
    sky_top, sky_bottom = rng.uniform(150, 230, 3), rng.uniform(190, 250, 3)
    rows = (vv / height)[..., None]
    image = (1.0 - rows) * sky_top + rows * sky_bottom
    facade_row = _facades(rng, camera, rays)
    image = np.where(facade_row[..., :1] > 0, facade_row[..., 1:], image)
    haze = np.clip((distance - 25.0) / 40.0, 0.0, 1.0)[..., None]
    on_ground = (distance < ground_extent_m * 0.6)[..., None]
    haze_colour = image
    ground_shaded = (1.0 - 0.6 * haze) * ground.astype(np.float32) + 0.6 * haze * haze_colour
    image = np.where(on_ground, ground_shaded, image)
    return np.clip(image, 0, 255).astype(np.uint8)


def _facades(rng: np.random.Generator, camera: Camera, rays: np.ndarray) -> np.ndarray:
    """[H, W, 4]: a mask channel and BGR of a wall of buildings 35–60 m ahead (a vertical plane)."""
    distance_m = float(rng.uniform(35.0, 60.0))
    forward = np.maximum(rays[..., 1], 1e-6)
    scale = distance_m / forward
    x_m = rays[..., 0] * scale
    z_m = camera.height_m + rays[..., 2] * scale
    edges = np.cumsum(rng.uniform(6.0, 18.0, 40)) - 120.0
    tops = rng.uniform(8.0, 30.0, len(edges))
    colours = rng.uniform(60, 210, (len(edges), 3))
    window_shade = rng.uniform(0.45, 0.75, len(edges))
    building = np.clip(np.searchsorted(edges, x_m) - 1, 0, len(edges) - 2)
    inside = (x_m >= edges[0]) & (x_m < edges[-1]) & (z_m >= 0.0) & (z_m <= tops[building]) & (rays[..., 1] > 0)
    windows = (np.mod(z_m, 3.0) > 1.0) & (np.mod(x_m - edges[building], 2.5) > 1.0)
    shade = np.where(windows, window_shade[building], 1.0)
    out = np.zeros(rays.shape[:2] + (4,), np.float32)
    out[..., 0] = inside
    out[..., 1:] = np.where(inside[..., None], colours[building] * shade[..., None], 0.0)
    return out
