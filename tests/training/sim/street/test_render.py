"""The street world's renderer: layout, looks, frames and what they report about each person."""

from __future__ import annotations

import copy
from functools import lru_cache

import numpy as np
import pytest

from training.sim.skeleton import JOINTS, J
from training.sim.street.camera import random_street_camera
from training.sim.street.render import (
    OBJECT_KINDS,
    RenderedFrame,
    StreetLook,
    StreetRenderer,
    random_layout,
    random_look,
)

SEEDS = (1, 4)


def upright(x: float, y: float, height: float = 1.75, heading_rad: float = 0.0) -> np.ndarray:
    """[15, 3] joints of a person standing at (x, y) facing ``heading_rad`` from +y (pelvis 0.93 m, shoulders 1.4 m
    for 1.75 m)."""
    s = height / 1.75
    forward = np.array([np.sin(heading_rad), np.cos(heading_rad), 0.0])
    left = np.array([-np.cos(heading_rad), np.sin(heading_rad), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    base = np.array([x, y, 0.0])
    p = {"pelvis": base + up * 0.93 * s, "neck": base + up * 1.47 * s}
    p["head"] = p["neck"] + up * 0.17 * s + forward * 0.02 * s
    for side, sign in (("l", 1.0), ("r", -1.0)):
        p[f"{side}_shoulder"] = base + up * 1.42 * s + sign * left * 0.2 * s
        p[f"{side}_elbow"] = p[f"{side}_shoulder"] - up * 0.32 * s + sign * left * 0.03 * s
        p[f"{side}_hand"] = p[f"{side}_elbow"] - up * 0.42 * s + forward * 0.03 * s
        p[f"{side}_hip"] = p["pelvis"] + sign * left * 0.1 * s
        p[f"{side}_knee"] = p[f"{side}_hip"] - up * 0.43 * s + forward * 0.02 * s
        p[f"{side}_ankle"] = p[f"{side}_knee"] - up * 0.43 * s
    return np.array([p[name] for name in JOINTS])


def _scene(seed: int):
    camera = random_street_camera(np.random.default_rng(seed), 2.0, 30.0)
    layout = random_layout(np.random.default_rng(seed + 100), camera)
    return camera, layout


@lru_cache(maxsize=None)
def _fresh_renderer(seed: int) -> StreetRenderer:
    camera, layout = _scene(seed)
    return StreetRenderer(np.random.default_rng(seed + 200), camera, layout, len(camera.speed_mps), 30.0)


def _renderer(seed: int) -> StreetRenderer:
    """A renderer in its initial state (same noise draws every time)."""
    return copy.deepcopy(_fresh_renderer(seed))


def _render(renderer: StreetRenderer, frame: int, people: list[np.ndarray], looks: list[StreetLook]) -> RenderedFrame:
    n = len(people)
    heights = [float(p[J["head"], 2] * 1.75 / 1.64) for p in people]
    phones = [people[0][J["r_hand"]] + [0.0, 0.0, 0.05]] + [None] * (n - 1) if n else []
    bags = [None] * n
    return renderer.render(frame, people, heights, looks, phones, bags)


@pytest.mark.parametrize("seed", SEEDS)
def test_frames_shapes_boxes_and_behind_camera(seed: int) -> None:
    renderer = _renderer(seed)
    camera = renderer.camera
    last = len(camera.speed_mps) - 1
    looks = [random_look(np.random.default_rng(seed + k)) for k in range(3)]
    for frame in (0, last // 2, last):
        cam_y = float(camera.position_m[frame, 1])
        people = [upright(0.4, cam_y + 10.0), upright(-0.8, cam_y + 16.0, 1.62, np.pi), upright(0.0, cam_y - 5.0)]
        out = _render(renderer, frame, people, looks)
        h, w = camera.height_px, camera.width_px
        assert out.image.shape == (h, w, 3) and out.image.dtype == np.uint8
        assert out.box_xyxy_px.shape == (3, 4) and out.depth_m.shape == (3,)
        assert out.shoulders_px.shape == (3, 2, 2) and out.visible_fraction.shape == (3,)
        for p in (0, 1):
            box = out.box_xyxy_px[p]
            assert np.all(np.isfinite(box)), (seed, frame, p)
            px, _ = camera.project(frame, people[p][[J["head"], J["l_ankle"], J["r_ankle"]]])
            assert np.all(px[:, 0] >= box[0]) and np.all(px[:, 0] <= box[2])
            assert np.all(px[:, 1] >= box[1]) and np.all(px[:, 1] <= box[3])
            assert 0.0 < out.visible_fraction[p] <= 1.0
            assert out.depth_m[p] > 0
        assert np.all(np.isnan(out.box_xyxy_px[2]))
        assert out.depth_m[2] <= 0
        assert out.visible_fraction[2] == 0.0


@pytest.mark.parametrize("seed", SEEDS)
def test_person_region_differs_from_the_empty_street(seed: int) -> None:
    frame = len(_scene(seed)[0].speed_mps) - 1
    cam_y = float(_scene(seed)[0].position_m[frame, 1])
    person = upright(0.4, cam_y + 9.0)
    look = random_look(np.random.default_rng(seed))
    with_person = _render(_renderer(seed), frame, [person], [look])
    empty = _render(_renderer(seed), frame, [], [])
    x0, y0, x1, y1 = with_person.box_xyxy_px[0]
    h, w = empty.image.shape[:2]
    xs = slice(max(int(x0), 0), min(int(np.ceil(x1)), w))
    ys = slice(max(int(y0), 0), min(int(np.ceil(y1)), h))
    diff = np.abs(with_person.image.astype(int) - empty.image.astype(int)).mean(axis=2)
    inside = diff[ys, xs].mean()
    assert inside > 12.0
    assert inside > 4.0 * max(diff[: h // 8].mean(), 0.5)  # far from the person only noise-free equality remains


@pytest.mark.parametrize("seed", SEEDS)
def test_visible_fraction_drops_behind_someone(seed: int) -> None:
    renderer = _renderer(seed)
    frame = len(renderer.camera.speed_mps) - 1
    cam = renderer.camera.position_m[frame]
    looks = [random_look(np.random.default_rng(seed + k)) for k in range(2)]
    ray = np.array([0.3, 1.0, 0.0]) / np.hypot(0.3, 1.0)
    front = np.array([cam[0], cam[1], 0.0]) + ray * 8.0
    back = np.array([cam[0], cam[1], 0.0]) + ray * 9.2
    alone = _render(renderer, frame, [upright(back[0], back[1], 1.7)], looks[1:])
    hidden = _render(renderer, frame, [upright(front[0], front[1], 1.8), upright(back[0], back[1], 1.7)], looks)
    assert alone.visible_fraction[0] > 0.9
    assert hidden.visible_fraction[0] > 0.9
    assert hidden.visible_fraction[1] < 0.6 * alone.visible_fraction[0]


@pytest.mark.parametrize("seed", SEEDS)
def test_layout_and_object_boxes(seed: int) -> None:
    camera, layout = _scene(seed)
    assert 10 <= len(layout.objects) <= 40
    assert 6.0 <= 2 * layout.road_half_width_m <= 10.0 + 1e-9
    assert layout.kerb_x_m[0] < 0.0 < layout.kerb_x_m[1]
    assert layout.facade_x_m[0] < layout.kerb_x_m[0] and layout.facade_x_m[1] > layout.kerb_x_m[1]
    assert layout.light in ("overcast", "noon", "low_sun", "dusk")
    assert abs(np.linalg.norm(layout.sun_direction) - 1.0) < 1e-9 and layout.sun_direction[2] > 0
    for obj in layout.objects:
        assert obj.kind in OBJECT_KINDS and obj.corners_m.shape == (8, 3)
        assert abs(obj.corners_m[:, 0].mean()) > 1.5  # nothing in the camera's lane
    frame = len(camera.speed_mps) - 1
    boxes, depth, kinds = layout.object_boxes_px(camera, frame)
    assert boxes.shape == (len(kinds), 4) and depth.shape == (len(kinds),)
    assert len(kinds) > 0
    assert np.all(np.isfinite(boxes)) and np.all(depth > 0)
    assert np.all(boxes[:, 2] >= boxes[:, 0]) and np.all(boxes[:, 3] >= boxes[:, 1])


def _striped() -> "object":
    from training.sim.street.render import _PATTERN_ID, _Cloth

    return _Cloth(_PATTERN_ID["hstripes"], np.array([230.0, 230.0, 230.0], np.float32), 0.06, 1.0, 0.0)


def _paint(a: tuple[float, float], b: tuple[float, float], size: int = 200) -> np.ndarray:
    from training.sim.street.render import _Canvas, _paint_capsule

    canvas = _Canvas(np.full((size, size, 3), 60, np.uint8))
    canvas.ident = 1
    _paint_capsule(canvas, np.array(a, float), np.array(b, float), 12.0, 10.0, np.array([40.0, 40.0, 160.0], np.float32), _striped(),
                   (0.6, 0.2, 0.3), 1.0, 0.45, 0.05, 0.0, 0.003, False)
    return canvas.image


def test_cloth_is_mapped_along_the_limb_and_moves_with_it() -> None:
    straight = _paint((100.0, 30.0), (100.0, 170.0)).astype(int)
    # Stripes across the limb: intensity along the axis changes many times, across it (centre) it is smooth.
    column = straight[40:160, 100, 2]
    assert np.count_nonzero(np.abs(np.diff(column)) > 20) >= 6
    # Shifted limb: the same picture shifted (the texture travels with the limb, not with the screen).
    moved = _paint((120.0, 40.0), (120.0, 180.0)).astype(int)
    assert np.abs(moved[40:180, 108:132] - straight[30:170, 88:112]).max() <= 1
    # A limb turned by 90 degrees carries its stripes round with it: now they change along x.
    turned = _paint((30.0, 100.0), (170.0, 100.0)).astype(int)
    assert np.abs(turned[100, 40:160, 2] - column).max() <= 2


def test_capsule_edges_are_anti_aliased_and_outlined() -> None:
    image = _paint((100.0, 30.0), (100.0, 170.0)).astype(int)
    row = image[100, 80:121].sum(axis=1)
    background = 180
    inside = row[np.abs(row - background) > 3]
    assert len(inside) >= 20
    edge_values = image[100, 86:90].sum(axis=1)
    assert np.any((edge_values > min(background, inside.min())) & (edge_values < max(background, inside.max())))
    # The silhouette is darker at its edge than at its centre (cylindrical shading plus an outline).
    assert image[100, 89].sum() < image[100, 100].sum()


def test_cloths_come_from_the_look_and_leave_the_scene_draws_alone() -> None:
    from training.sim.street.render import _cloths

    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    look = random_look(rng_a)
    random_look(rng_b)
    _cloths(look)
    assert rng_a.random() == rng_b.random()
    first, again = _cloths(look), _cloths(look)
    assert first[0].pattern == again[0].pattern and np.array_equal(first[1].second, again[1].second)


@pytest.mark.parametrize("seed", SEEDS)
def test_near_person_is_shaded_and_textured(seed: int) -> None:
    renderer = _renderer(seed)
    frame = len(renderer.camera.speed_mps) - 1
    cam = renderer.camera.position_m[frame]
    person = upright(0.3, float(cam[1]) + 4.0, 1.75, np.pi)  # 4 m ahead, facing the camera
    out = _render(renderer, frame, [person], [random_look(np.random.default_rng(seed))])
    x0, y0, x1, y1 = out.box_xyxy_px[0]
    assert y1 - y0 > 150
    gray = out.image.astype(float).mean(axis=2)
    region = gray[int(y0 + 0.2 * (y1 - y0)): int(y0 + 0.5 * (y1 - y0)), int(x0 + 0.2 * (x1 - x0)): int(x1 - 0.2 * (x1 - x0))]
    assert region.std() > 6.0  # shaded, textured cloth, not one flat colour
