"""Drawing simulated people into video frames with NumPy and OpenCV.

Each body is a set of textured limbs (torso, upper arms, forearms, thighs, shins), a head, hands,
feet and, for a phone in the hand, the phone. A limb is a quad between two projected joints; its
cloth texture is mapped onto it with an affine warp, so the texture moves with the limb (arms
differently from the torso) and optical flow has something to follow. People are painted far to
near and, within a body, limbs far to near: depth order and occlusion come from that. Frames then
get a shadow under each person, a slow lighting drift, sensor noise, and MPEG-4 compression when
written.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from training.sim.appearance import TEXTURE_SIZE_PX, Appearance
from training.sim.camera import Camera
from training.sim.signals import smooth_noise
from training.sim.skeleton import J

_SUBPIXEL_BITS = 4
_SUBPIXEL = float(1 << _SUBPIXEL_BITS)

# (from joint, to joint, width at the start and at the end as fractions of body height, texture)
_LIMBS: tuple[tuple[str, str, float, float, str], ...] = (
    ("l_hip", "l_knee", 0.085, 0.07, "trousers"),
    ("l_knee", "l_ankle", 0.065, 0.055, "trousers"),
    ("r_hip", "r_knee", 0.085, 0.07, "trousers"),
    ("r_knee", "r_ankle", 0.065, 0.055, "trousers"),
    ("l_shoulder", "l_elbow", 0.058, 0.05, "sleeve"),
    ("l_elbow", "l_hand", 0.05, 0.04, "forearm"),
    ("r_shoulder", "r_elbow", 0.058, 0.05, "sleeve"),
    ("r_elbow", "r_hand", 0.05, 0.04, "forearm"),
)


@dataclass(frozen=True)
class FrameAnnotation:
    """What was drawn of each person in one frame (P people).

    Attributes:
        box_xyxy_px: float64 [P, 4] full-body box (unclipped); NaN rows for people not drawn.
        depth_m: float64 [P] camera depth of the pelvis (inf when behind the camera).
        shoulders_px: float64 [P, 2, 2] projected left and right shoulders (x, y).
        drawn_order: list of person indexes in the order painted (far to near).
    """

    box_xyxy_px: np.ndarray
    depth_m: np.ndarray
    shoulders_px: np.ndarray
    drawn_order: list[int]


def _quad(a: np.ndarray, b: np.ndarray, width_a: float, width_b: float) -> np.ndarray:
    """[4, 2] corners of a quad from pixel point ``a`` to ``b`` with widths ``width_a`` and ``width_b`` (px)."""
    axis = b - a
    length = float(np.hypot(axis[0], axis[1]))
    if length < 1e-3:
        axis, length = np.array([0.0, 1.0]), 1.0
    normal = np.array([-axis[1], axis[0]]) / length
    return np.array([a + normal * width_a / 2, a - normal * width_a / 2, b - normal * width_b / 2, b + normal * width_b / 2])


def _paint_textured(frame: np.ndarray, quad: np.ndarray, texture: np.ndarray) -> None:
    """Warp ``texture`` onto the convex ``quad`` [4, 2] (pixels) of ``frame`` in place."""
    height, width = frame.shape[:2]
    x0, y0 = np.floor(quad.min(axis=0)).astype(int)
    x1, y1 = np.ceil(quad.max(axis=0)).astype(int) + 1
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, width), min(y1, height)
    if x1 <= x0 or y1 <= y0:
        return
    tw, th = TEXTURE_SIZE_PX
    src = np.float32([[0, 0], [tw - 1, 0], [tw - 1, th - 1]])
    dst = (quad[:3] - [x0, y0]).astype(np.float32)
    warp = cv2.getAffineTransform(src, dst)
    roi = frame[y0:y1, x0:x1]
    warped = cv2.warpAffine(texture, warp, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillConvexPoly(mask, np.round((quad - [x0, y0]) * _SUBPIXEL).astype(np.int32), 255, cv2.LINE_AA, _SUBPIXEL_BITS)
    cv2.copyTo(warped, mask, roi)


def _ellipse(frame: np.ndarray, centre: np.ndarray, axes: tuple[float, float], angle_deg: float, colour) -> None:
    cv2.ellipse(
        frame,
        (int(round(centre[0] * _SUBPIXEL)), int(round(centre[1] * _SUBPIXEL))),
        (max(1, int(round(axes[0] * _SUBPIXEL))), max(1, int(round(axes[1] * _SUBPIXEL)))),
        angle_deg,
        0,
        360,
        colour,
        -1,
        cv2.LINE_AA,
        _SUBPIXEL_BITS,
    )


def _shadow(frame: np.ndarray, camera: Camera, ground_xy: np.ndarray, radius_m: float) -> None:
    centre = np.array([ground_xy[0], ground_xy[1], 0.0])
    points, depth = camera.project(np.array([centre, centre + [radius_m, 0, 0], centre + [0, radius_m, 0]]))
    if depth.min() <= 0.3:
        return
    ax = float(np.linalg.norm(points[1] - points[0]))
    ay = float(np.linalg.norm(points[2] - points[0]))
    x0, y0 = np.floor(points[0] - [ax, ay]).astype(int)
    x1, y1 = np.ceil(points[0] + [ax, ay]).astype(int) + 1
    height, width = frame.shape[:2]
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, width), min(y1, height)
    if x1 <= x0 or y1 <= y0:
        return
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    _ellipse(mask, points[0] - [x0, y0], (ax, ay), 0.0, 255)
    roi = frame[y0:y1, x0:x1]
    darker = (roi.astype(np.uint16) * 170 >> 8).astype(np.uint8)
    cv2.copyTo(darker, mask, roi)


def draw_person(
    frame: np.ndarray,
    camera: Camera,
    joints_m: np.ndarray,
    height_m: float,
    look: Appearance,
    phone_m: np.ndarray | None,
    textures: dict[str, np.ndarray],
) -> np.ndarray | None:
    """Paint one person (joints [J, 3] world metres) into ``frame``; return its box [4] xyxy px.

    ``phone_m`` [3] is drawn as a dark slab when the phone is in the hand (None otherwise).
    Returns None when the person is behind the camera.
    """
    points, depth = camera.project(joints_m)
    if depth.min() <= 0.3:
        return None
    focal = camera.fx_px
    pelvis_depth = float(depth[J["pelvis"]])
    scale_px = focal * height_m / pelvis_depth
    parts: list[tuple[float, object]] = []
    for start, end, width_a, width_b, texture in _LIMBS:
        a, b = points[J[start]], points[J[end]]
        quad = _quad(a, b, width_a * scale_px, width_b * scale_px)
        parts.append((float(depth[J[start]] + depth[J[end]]) / 2, ("quad", quad, texture)))
    shoulder_span = float(np.linalg.norm(points[J["l_shoulder"]] - points[J["r_shoulder"]]))
    torso_width = max(shoulder_span * 1.15, 0.16 * scale_px)
    hip_centre = (points[J["l_hip"]] + points[J["r_hip"]]) / 2
    neck = points[J["neck"]]
    torso = _quad(hip_centre, neck, torso_width * 0.85, torso_width)
    parts.append((pelvis_depth, ("quad", torso, "shirt")))
    head_radius = 0.065 * scale_px
    parts.append((float(depth[J["head"]]), ("head", points[J["head"]], head_radius)))
    for hand in ("l_hand", "r_hand"):
        parts.append((float(depth[J[hand]]) - 0.01, ("dot", points[J[hand]], 0.028 * scale_px, look.skin_bgr)))
    for ankle in ("l_ankle", "r_ankle"):
        parts.append((float(depth[J[ankle]]), ("dot", points[J[ankle]] + [0, 0.01 * scale_px], 0.035 * scale_px, look.shoe_bgr)))
    if phone_m is not None:
        phone_px, phone_depth = camera.project(phone_m[None])
        parts.append((float(phone_depth[0]) - 0.02, ("phone", phone_px[0], 0.04 * scale_px)))
    parts.sort(key=lambda item: -item[0])
    for _, part in parts:
        kind = part[0]  # type: ignore[index]
        if kind == "quad":
            _paint_textured(frame, part[1], textures[part[2]])  # type: ignore[index]
        elif kind == "head":
            centre, radius = part[1], part[2]  # type: ignore[index]
            _ellipse(frame, centre, (radius * 0.8, radius), 0.0, look.skin_bgr)
            _ellipse(frame, centre - [0, radius * 0.35], (radius * 0.82, radius * 0.7), 0.0, look.hair_bgr)
        elif kind == "dot":
            _ellipse(frame, part[1], (part[2], part[2]), 0.0, part[3])  # type: ignore[index]
        else:
            centre, size = part[1], part[2]  # type: ignore[index]
            _ellipse(frame, centre, (size * 0.5, size), 0.0, (30, 30, 30))
    corners = [quad for _, part in parts if part[0] == "quad" for quad in [part[1]]]  # type: ignore[index]
    extent = np.concatenate(corners + [points[J["head"]][None] - head_radius, points[J["head"]][None] + head_radius])
    foot = points[[J["l_ankle"], J["r_ankle"]]] + [0, 0.045 * scale_px]
    extent = np.concatenate([extent, foot])
    return np.concatenate([extent.min(axis=0), extent.max(axis=0)])


def person_textures(look: Appearance) -> dict[str, np.ndarray]:
    """The texture of each limb kind for ``look``."""
    skin = np.empty_like(look.shirt)
    skin[:] = look.skin_bgr
    skin = np.clip(skin.astype(np.int16) + (look.shirt.astype(np.int16) - look.shirt.mean()) // 6, 0, 255).astype(np.uint8)
    return {
        "shirt": look.shirt,
        "sleeve": look.sleeve,
        "forearm": skin if look.short_sleeves else look.sleeve,
        "trousers": look.trousers,
    }


class FrameRenderer:
    """Draws the frames of one scene: static background, people, shadows, light, noise.

    Args:
        rng: randomness of lighting drift and sensor noise.
        camera: the scene's camera.
        background: uint8 [H, W, 3] empty scene.
        frame_count: number of frames to be drawn (for the lighting drift curve).
        fps: frame rate.
    """

    def __init__(self, rng: np.random.Generator, camera: Camera, background: np.ndarray, frame_count: int, fps: float):
        self.camera = camera
        self.background = background
        count = max(frame_count, 2)
        self.gain = 1.0 + smooth_noise(rng, count, 1.0 / fps, 0.05, 0.04) + np.linspace(0, rng.uniform(-0.08, 0.08), count)
        noise_std = float(rng.uniform(2.0, 5.0))
        height, width = background.shape[:2]
        self.noise_bank = [
            np.clip(128.0 + noise_std * rng.standard_normal((height, width, 3), dtype=np.float32), 0, 255).astype(np.uint8)
            for _ in range(6)
        ]
        self.rng = rng

    def render(
        self,
        index: int,
        joints_m: list[np.ndarray],
        heights_m: list[float],
        looks: list[Appearance],
        textures: list[dict[str, np.ndarray]],
        phones_m: list[np.ndarray | None],
    ) -> tuple[np.ndarray, FrameAnnotation]:
        """Frame ``index`` with people whose joints are ``joints_m`` (each [J, 3])."""
        frame = self.background.copy()
        people = len(joints_m)
        depth = np.array([float(self.camera.to_camera(j[J["pelvis"]])[2]) for j in joints_m])
        boxes = np.full((people, 4), np.nan)
        shoulders = np.zeros((people, 2, 2))
        order = [int(p) for p in np.argsort(-depth) if depth[p] > 0.3]
        for person in order:
            pelvis = joints_m[person][J["pelvis"]]
            _shadow(frame, self.camera, pelvis[:2], 0.3 * heights_m[person] / 1.75)
        for person in order:
            box = draw_person(frame, self.camera, joints_m[person], heights_m[person], looks[person], phones_m[person], textures[person])
            if box is not None:
                boxes[person] = box
                px, _ = self.camera.project(joints_m[person][[J["l_shoulder"], J["r_shoulder"]]])
                shoulders[person] = px
        noise = self.noise_bank[int(self.rng.integers(len(self.noise_bank)))]
        frame = cv2.addWeighted(frame, float(self.gain[index]), noise, 1.0, -128.0)
        return frame, FrameAnnotation(boxes, depth, shoulders, order)
