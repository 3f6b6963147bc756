"""Drawing the street world: a street laid out per scene, shaded capsule people, a moving dashcam's frames.

Written apart from the studio renderer (``training.sim.render``) so that it is wrong in other ways. There, limbs
are affine-warped cloth quads over a static precomputed photo-like background. Here the camera moves, so every
frame is built anew: a sky gradient, the ground (asphalt, lane markings, crossing, kerbs, paving) warped from a
texture ripmap through the camera's ground homography, facades as perspective-warped vertical planes (clipped to
the near plane), street furniture (parked cars, poles, trees, benches, bins, signs) as shaded boxes, people as
capsules and polygons shaded per pixel as sunlit cylinders with cloth (stripes, checks, prints, denim, folds)
mapped along each limb's axis, anti-aliased outlines, shaped shoulders, hair, faces with features when big
enough, with coats, bags, hats and phones, and their cast shadows projected along the sun onto the ground. Objects and people
are painted far to near together, so a parked car hides whoever stands behind it. The frame then gets a zoom
motion blur from the vehicle's speed, light gain, tint and exposure drift, vignetting, sensor noise and a JPEG
round trip at a per-scene quality (block artefacts of a low-bitrate dashcam).

Box corner order (``StreetObject.corners_m``): corner ``i`` has local (x, y, z) = (bit 0, bit 1, bit 2) of ``i``,
i.e. 0 = (x-, y-, z-), 1 = (x+, y-, z-), 2 = (x-, y+, z-), ..., 7 = (x+, y+, z+), possibly rotated about z.

Everything drawn is simulated.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from training.sim.signals import smooth_noise
from training.sim.skeleton import J
from training.sim.street.camera import StreetCamera

LIGHTS: tuple[str, ...] = ("overcast", "noon", "low_sun", "dusk")
OBJECT_KINDS: tuple[str, ...] = ("car", "pole", "bench", "bin", "tree", "sign")
NEAR_M = 0.2
"""Near plane (camera depth, metres) that every polygon is clipped against before projection."""

_ID_SCALE = 0.5
"""Resolution of the per-pixel painter id buffer (for visible fractions) relative to the frame."""

_OBJECT_ID = 255
_FACES = ((0, 2, 6, 4), (1, 5, 7, 3), (0, 4, 5, 1), (2, 3, 7, 6), (0, 1, 3, 2), (4, 6, 7, 5))

# Per light: (sky zenith BGR, sky horizon BGR, final tint BGR, gain, cast-shadow strength, noise std range)
_LIGHT_STYLE: dict[str, tuple[tuple[int, int, int], tuple[int, int, int], tuple[float, float, float], float, float, tuple[float, float]]] = {
    "overcast": ((196, 190, 184), (222, 222, 220), (1.02, 1.0, 0.96), 0.92, 0.0, (2.0, 3.5)),
    "noon": ((210, 150, 85), (238, 218, 196), (0.97, 1.0, 1.03), 1.04, 0.55, (1.5, 3.0)),
    "low_sun": ((200, 165, 130), (160, 205, 242), (0.84, 0.97, 1.14), 0.95, 0.5, (2.0, 3.5)),
    "dusk": ((120, 72, 42), (150, 128, 140), (1.18, 0.95, 0.78), 0.5, 0.18, (5.0, 9.0)),
}


# ----------------------------------------------------------------------------------------------------------------
# Layout
# ----------------------------------------------------------------------------------------------------------------


def _box_corners(centre: np.ndarray, size: np.ndarray, yaw_rad: float = 0.0) -> np.ndarray:
    """float [8, 3] corners of a box with bottom-centre ``centre`` [3], size (x, y, z) [3], rotated by yaw."""
    bits = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=float)
    local = (bits - [0.5, 0.5, 0.0]) * np.asarray(size, dtype=float)
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return local @ rot.T + np.asarray(centre, dtype=float)


@dataclass(frozen=True)
class StreetObject:
    """Street furniture that a real person detector mistakes for people now and then.

    Attributes:
        kind: one of :data:`OBJECT_KINDS` ("car", "pole", "bench", "bin", "tree", "sign").
        corners_m: float [8, 3] world corners (metres) of its box, order in the module docstring; a pole, sign or
            tree is a thin tall box (a tree's canopy is a sphere of radius 0.28 × box height under its top).
    """

    kind: str
    corners_m: np.ndarray


@dataclass(frozen=True)
class StreetLayout:
    """One street: a road along the world y axis, sidewalks, facades, furniture and the light.

    Attributes:
        road_half_width_m: half the road width (kerb to kerb), metres.
        road_centre_x_m: x of the road's centre line.
        kerb_x_m: x of the left and right kerb.
        facade_x_m: x of the building fronts (far edge of each sidewalk); see ``facade_sides``.
        objects: the street furniture.
        light: one of :data:`LIGHTS`.
        sun_direction: float [3] unit vector toward the sun (world).
        y_range_m: (start, end) of the laid-out street along y, metres.
        facade_sides: whether each side (left, right) has buildings (else a low hedge at ``facade_x_m``).
        crossing_y_m: near edge (y) of a 4 m zebra crossing across the road, or None.
        two_way: whether a dashed centre line separates the camera's lane from oncoming traffic.
    """

    road_half_width_m: float
    road_centre_x_m: float
    kerb_x_m: tuple[float, float]
    facade_x_m: tuple[float, float]
    objects: tuple[StreetObject, ...]
    light: str
    sun_direction: np.ndarray
    y_range_m: tuple[float, float] = (-70.0, 75.0)
    facade_sides: tuple[bool, bool] = (True, True)
    crossing_y_m: float | None = None
    two_way: bool = True

    def object_boxes_px(self, camera: StreetCamera, frame: int) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """(boxes float [K, 4] xyxy px (unclipped), depth_m [K], kinds) of the objects in front of the camera at frame.

        An object is in front when all its corners lie beyond the near plane; depth is the camera depth of its box
        centre. K may be 0 (arrays of shape [0, 4] and [0]).
        """
        if not self.objects:
            return np.zeros((0, 4)), np.zeros(0), []
        corners = np.stack([o.corners_m for o in self.objects])
        cam = camera.to_camera(frame, corners)
        front = np.all(cam[..., 2] > NEAR_M, axis=1)
        px, _ = camera.project(frame, corners[front])
        boxes = np.concatenate([px.min(axis=1), px.max(axis=1)], axis=1) if front.any() else np.zeros((0, 4))
        depth = cam[front].mean(axis=1)[:, 2]
        kinds = [o.kind for o, f in zip(self.objects, front) if f]
        return boxes.reshape(-1, 4), depth, kinds


def random_layout(rng: np.random.Generator, camera: StreetCamera) -> StreetLayout:
    """A street for ``camera``'s drive: from behind its start position to ~75 m ahead of y = 0.

    Road 6–10 m wide with the camera's lane centred near x = 0, sidewalks 2–5 m, facades on one or both sides,
    parking lanes with cars, street lights, trees, benches, bins and signs (10–40 objects), a crossing in half the
    scenes, and one of four lights.
    """
    y0 = float(min(camera.position_m[0, 1] - 10.0, -12.0))
    y1 = 75.0
    park = [bool(rng.random() < 0.5), bool(rng.random() < 0.65)]
    kerb_r = 1.55 + float(rng.uniform(0.1, 0.6)) + (2.1 if park[1] else 0.0)
    width_min = max(6.0, kerb_r + 1.6 + (2.1 if park[0] else 0.0))
    width = float(rng.uniform(width_min, max(width_min, 10.0)))
    kerb_l = kerb_r - width
    two_way = kerb_l < -1.6 - 2.6 - (2.1 if park[0] else 0.0)
    side_walk = rng.uniform(2.0, 5.0, size=2)
    facade = (kerb_l - float(side_walk[0]), kerb_r + float(side_walk[1]))
    sides = (bool(rng.random() < 0.85), bool(rng.random() < 0.85))
    if not any(sides):
        sides = (sides[0], True)
    crossing = float(rng.uniform(4.0, 22.0)) if rng.random() < 0.5 else None

    objects: list[StreetObject] = []
    # Parked cars, in runs along the parking lanes (same direction as traffic on the right, mixed on the left).
    for side, kerb in ((0, kerb_l), (1, kerb_r)):
        if not park[side]:
            continue
        y = y0 + float(rng.uniform(0.0, 6.0))
        occupancy = float(rng.uniform(0.35, 0.8))
        while y < y1 - 5.0:
            length, car_w = float(rng.uniform(3.9, 4.9)), float(rng.uniform(1.7, 1.9))
            if crossing is not None and y + length > crossing - 5.0 and y < crossing + 6.0:
                y = crossing + 6.0
                continue
            if rng.random() < occupancy:
                x = kerb + (0.25 + car_w / 2.0) * (1 if side == 0 else -1)
                facing = 1.0 if (side == 1 or rng.random() < 0.5) else -1.0
                yaw = float(rng.normal(0.0, 0.02)) + (0.0 if facing > 0 else np.pi)
                size = np.array([car_w, length, float(rng.uniform(1.4, 1.65))])
                objects.append(StreetObject("car", _box_corners(np.array([x, y + length / 2, 0.0]), size, yaw)))
            y += length + float(rng.uniform(0.6, 3.0))
    # Sidewalk furniture.
    trees = rng.random() < 0.55
    for side, kerb, front in ((0, kerb_l, facade[0]), (1, kerb_r, facade[1])):
        sign = -1.0 if side == 0 else 1.0
        y = y0 + float(rng.uniform(0.0, 20.0))
        while y < y1:  # street lights near the kerb
            objects.append(StreetObject("pole", _box_corners(np.array([kerb + sign * 0.5, y, 0.0]), [0.16, 0.16, rng.uniform(4.0, 6.5)])))
            y += float(rng.uniform(18.0, 32.0))
        if trees:
            y = y0 + float(rng.uniform(0.0, 10.0))
            while y < y1:
                height = float(rng.uniform(4.0, 7.5))
                objects.append(StreetObject("tree", _box_corners(np.array([kerb + sign * 1.0, y, 0.0]), [0.3, 0.3, height])))
                y += float(rng.uniform(8.0, 16.0))
        for _ in range(int(rng.integers(0, 4))):
            y = float(rng.uniform(y0 + 5.0, y1 - 5.0))
            kind = str(rng.choice(["bench", "bin", "sign"], p=[0.35, 0.4, 0.25]))
            if kind == "bench":
                at_front = rng.random() < 0.5
                x = (front - sign * 0.45) if at_front else (kerb + sign * 1.4)
                objects.append(StreetObject("bench", _box_corners(np.array([x, y, 0.0]), [0.55, rng.uniform(1.4, 1.9), 0.85])))
            elif kind == "bin":
                x = kerb + sign * float(rng.uniform(0.5, 1.2))
                objects.append(StreetObject("bin", _box_corners(np.array([x, y, 0.0]), [0.5, 0.5, rng.uniform(0.8, 1.1)])))
            else:
                objects.append(StreetObject("sign", _box_corners(np.array([kerb + sign * 0.35, y, 0.0]), [0.06, 0.6, rng.uniform(2.3, 2.9)])))
    rng.shuffle(objects)  # type: ignore[arg-type]
    cars = [o for o in objects if o.kind == "car"]
    others = [o for o in objects if o.kind != "car"]
    total = int(rng.integers(10, 41))
    keep_cars = cars[: min(len(cars), max(total - min(len(others), 6), int(0.6 * total)))]
    kept = keep_cars + others[: max(0, total - len(keep_cars))]
    while len(kept) < 10:
        side = int(rng.integers(2))
        kerb, sign = ((kerb_l, -1.0), (kerb_r, 1.0))[side]
        kept.append(StreetObject("bin", _box_corners(np.array([kerb + sign * 0.8, rng.uniform(y0 + 5, y1 - 5), 0.0]), [0.5, 0.5, 0.95])))

    light = str(rng.choice(LIGHTS, p=[0.3, 0.3, 0.25, 0.15]))
    elevation = {"overcast": (35.0, 60.0), "noon": (50.0, 72.0), "low_sun": (8.0, 22.0), "dusk": (2.0, 7.0)}[light]
    elev = np.radians(rng.uniform(*elevation))
    azim = rng.uniform(0.0, 2.0 * np.pi)
    sun = np.array([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])
    return StreetLayout(
        road_half_width_m=width / 2.0,
        road_centre_x_m=(kerb_l + kerb_r) / 2.0,
        kerb_x_m=(kerb_l, kerb_r),
        facade_x_m=facade,
        objects=tuple(kept),
        light=light,
        sun_direction=sun,
        y_range_m=(y0, y1),
        facade_sides=sides,
        crossing_y_m=crossing,
        two_way=bool(two_way),
    )


# ----------------------------------------------------------------------------------------------------------------
# Looks
# ----------------------------------------------------------------------------------------------------------------

_SKINS = ((185, 205, 240), (150, 180, 225), (120, 150, 200), (90, 120, 170), (60, 85, 130), (45, 60, 95))
_HAIRS = ((20, 20, 25), (30, 40, 60), (40, 70, 110), (90, 140, 190), (150, 150, 155), (25, 30, 40))
_CLOTHES = (
    (30, 30, 30), (200, 200, 200), (120, 60, 20), (40, 40, 140), (50, 110, 50), (160, 120, 60), (70, 70, 80),
    (30, 60, 130), (160, 160, 90), (100, 30, 90), (200, 170, 120), (60, 90, 110), (20, 20, 60), (235, 235, 235),
)


@dataclass(frozen=True)
class StreetLook:
    """How one person looks (colours BGR 0–255).

    Attributes:
        skin_bgr, hair_bgr, top_bgr, bottom_bgr, shoe_bgr: colours of skin, hair, top (and coat), trousers, shoes.
        coat: a long coat or dress, a loose trapezoid from the waist to the knees that swings with the legs.
        backpack: a backpack behind the torso.
        shoulder_bag: the person carries a shoulder bag (drawn at the bag position passed to render).
        hat: a hat or cap.
        build: 0.85–1.2 width factor.
        bag_bgr, hat_bgr: colours of bags and hat.
        long_sleeves: sleeves down to the wrist (else forearms in skin colour).
    """

    skin_bgr: tuple[int, int, int]
    hair_bgr: tuple[int, int, int]
    top_bgr: tuple[int, int, int]
    bottom_bgr: tuple[int, int, int]
    shoe_bgr: tuple[int, int, int]
    coat: bool
    backpack: bool
    shoulder_bag: bool
    hat: bool
    build: float
    bag_bgr: tuple[int, int, int] = (40, 40, 45)
    hat_bgr: tuple[int, int, int] = (50, 50, 60)
    long_sleeves: bool = True


def _jitter(rng: np.random.Generator, bgr: tuple[int, int, int], spread: float) -> tuple[int, int, int]:
    values = np.clip(np.asarray(bgr, dtype=float) * rng.uniform(1.0 - spread, 1.0 + spread) + rng.normal(0.0, 6.0, 3), 5, 250)
    return (int(values[0]), int(values[1]), int(values[2]))


def random_look(rng: np.random.Generator) -> StreetLook:
    """A look: skin and hair from human ranges, clothes from a street palette, 25 % coats, 20 % backpacks."""
    pick = lambda palette: palette[int(rng.integers(len(palette)))]  # noqa: E731
    return StreetLook(
        skin_bgr=_jitter(rng, pick(_SKINS), 0.08),
        hair_bgr=_jitter(rng, pick(_HAIRS), 0.15),
        top_bgr=_jitter(rng, pick(_CLOTHES), 0.15),
        bottom_bgr=_jitter(rng, pick(_CLOTHES[:9]), 0.15),
        shoe_bgr=_jitter(rng, pick(((25, 25, 25), (60, 60, 70), (220, 220, 220), (40, 60, 90))), 0.1),
        coat=bool(rng.random() < 0.25),
        backpack=bool(rng.random() < 0.2),
        shoulder_bag=bool(rng.random() < 0.25),
        hat=bool(rng.random() < 0.15),
        build=float(rng.uniform(0.85, 1.2)),
        bag_bgr=_jitter(rng, pick(((35, 35, 40), (30, 50, 90), (90, 60, 40), (40, 40, 120), (140, 140, 140))), 0.1),
        hat_bgr=_jitter(rng, pick(((40, 40, 40), (130, 60, 30), (60, 60, 150), (180, 180, 180))), 0.1),
        long_sleeves=bool(rng.random() < 0.65),
    )


# ----------------------------------------------------------------------------------------------------------------
# Rendered frame
# ----------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RenderedFrame:
    """One finished frame and what was drawn of each of its P people.

    Attributes:
        image: uint8 [H, W, 3] BGR, final (after light, blur, noise and compression artefacts).
        box_xyxy_px: float [P, 4] each person's full-body box as drawn (unclipped; NaN when not drawn / behind camera).
        depth_m: float [P] camera depth of the pelvis, metres (<= 0 when behind the camera).
        shoulders_px: float [P, 2, 2] projected (left, right) shoulder (x, y) px.
        visible_fraction: float [P] share of the person's drawn in-frame pixels not covered by someone nearer or by
            an object in front (0..1; 0 when not drawn), from a half-resolution painter id buffer.
    """

    image: np.ndarray
    box_xyxy_px: np.ndarray
    depth_m: np.ndarray
    shoulders_px: np.ndarray
    visible_fraction: np.ndarray


# ----------------------------------------------------------------------------------------------------------------
# Low-level drawing
# ----------------------------------------------------------------------------------------------------------------

_SHIFT = 2
_SUB = float(1 << _SHIFT)


def _clip_near(points_cam: np.ndarray, near: float = NEAR_M) -> np.ndarray:
    """Polygon [N, 3] (camera frame) clipped to depth >= near (Sutherland–Hodgman); [M, 3], M may be 0."""
    z = points_cam[:, 2]
    if np.all(z >= near):
        return points_cam
    if np.all(z < near):
        return points_cam[:0]
    out = []
    n = len(points_cam)
    for i in range(n):
        a, b = points_cam[i], points_cam[(i + 1) % n]
        if a[2] >= near:
            out.append(a)
        if (a[2] >= near) != (b[2] >= near):
            t = (near - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.array(out) if out else points_cam[:0]


class _Canvas:
    """The frame being painted plus a half-resolution painter id buffer (who painted each pixel last)."""

    def __init__(self, image: np.ndarray) -> None:
        self.image = image
        h, w = image.shape[:2]
        self.ids = np.zeros((int(round(h * _ID_SCALE)), int(round(w * _ID_SCALE))), np.uint8)
        self.ident = 0

    def poly(self, pts: np.ndarray, colour: tuple[float, float, float], ids: bool = True) -> None:
        """Convex polygon pts [N, 2] px (``ids``: also into the id buffer)."""
        if len(pts) < 3:
            return
        cv2.fillConvexPoly(self.image, np.round(pts * _SUB).astype(np.int32), colour, cv2.LINE_AA, _SHIFT)
        if ids:
            cv2.fillConvexPoly(self.ids, np.round(pts * (_ID_SCALE * _SUB)).astype(np.int32), self.ident, cv2.LINE_8, _SHIFT)

    def circle(self, centre: np.ndarray, radius: float, colour: tuple[float, float, float], ids: bool = True) -> None:
        cx, cy = int(round(centre[0] * _SUB)), int(round(centre[1] * _SUB))
        cv2.circle(self.image, (cx, cy), max(int(round(radius * _SUB)), 1), colour, -1, cv2.LINE_AA, _SHIFT)
        if ids:
            k = _ID_SCALE
            cv2.circle(self.ids, (int(cx * k), int(cy * k)), max(int(round(radius * k * _SUB)), 1), self.ident, -1, cv2.LINE_8, _SHIFT)

    def ellipse(self, centre: np.ndarray, axes: tuple[float, float], angle_deg: float, colour: tuple[float, float, float]) -> None:
        cx, cy = int(round(centre[0] * _SUB)), int(round(centre[1] * _SUB))
        ax = (max(int(round(axes[0] * _SUB)), 1), max(int(round(axes[1] * _SUB)), 1))
        cv2.ellipse(self.image, (cx, cy), ax, angle_deg, 0, 360, colour, -1, cv2.LINE_AA, _SHIFT)
        k = _ID_SCALE
        cv2.ellipse(self.ids, (int(cx * k), int(cy * k)), (max(int(ax[0] * k), 1), max(int(ax[1] * k), 1)), angle_deg, 0, 360,
                    self.ident, -1, cv2.LINE_8, _SHIFT)

    def capsule(self, a: np.ndarray, b: np.ndarray, ra: float, rb: float, colour: tuple[float, float, float], ids: bool = True) -> None:
        """Tapered capsule from a to b (px) with end radii ra, rb (px)."""
        d = b - a
        length = float(np.hypot(d[0], d[1]))
        if length < 0.5:
            self.circle(a, max(ra, rb), colour, ids)
            return
        n = np.array([-d[1], d[0]]) / length
        self.poly(np.array([a + n * ra, b + n * rb, b - n * rb, a - n * ra]), colour, ids)
        self.circle(a, ra, colour, ids)
        self.circle(b, rb, colour, ids)

    def capsule_ids(self, a: np.ndarray, b: np.ndarray, ra: float, rb: float) -> None:
        """The silhouette of a tapered capsule into the id buffer only."""
        k = _ID_SCALE * _SUB
        d = b - a
        length = float(np.hypot(d[0], d[1]))
        if length >= 0.5:
            n = np.array([-d[1], d[0]]) / length
            quad = np.array([a + n * ra, b + n * rb, b - n * rb, a - n * ra])
            cv2.fillConvexPoly(self.ids, np.round(quad * k).astype(np.int32), self.ident, cv2.LINE_8, _SHIFT)
        for c, r in ((a, ra), (b, rb)):
            cv2.circle(self.ids, (int(round(c[0] * k)), int(round(c[1] * k))), max(int(round(r * k)), 1), self.ident, -1, cv2.LINE_8, _SHIFT)

    def gradient_poly(self, pts: np.ndarray, top: np.ndarray, bottom: np.ndarray) -> None:
        """Convex polygon filled with a vertical gradient from ``top`` to ``bottom`` colour (BGR floats)."""
        h, w = self.image.shape[:2]
        x0, y0 = np.floor(pts.min(axis=0)).astype(int)
        x1, y1 = np.ceil(pts.max(axis=0)).astype(int) + 1
        cx0, cy0, cx1, cy1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
        if cx1 <= cx0 or cy1 <= cy0:
            return
        roi = self.image[cy0:cy1, cx0:cx1]
        mask = np.zeros(roi.shape[:2], np.uint8)
        cv2.fillConvexPoly(mask, np.round((pts - [cx0, cy0]) * _SUB).astype(np.int32), 255, cv2.LINE_AA, _SHIFT)
        t = ((np.arange(cy0, cy1) - y0) / max(y1 - y0, 1)).astype(np.float32)[:, None]
        column = (top[None, :] * (1 - t) + bottom[None, :] * t).astype(np.uint8)[:, None, :]
        grad = cv2.resize(column, (cx1 - cx0, cy1 - cy0), interpolation=cv2.INTER_NEAREST)
        cv2.copyTo(grad, mask, roi)
        cv2.fillConvexPoly(self.ids, np.round(pts * (_ID_SCALE * _SUB)).astype(np.int32), self.ident, cv2.LINE_8, _SHIFT)


def _shade(colour: tuple[int, int, int] | np.ndarray, factor: float) -> tuple[float, float, float]:
    """``colour`` × ``factor``, clipped to 0..255, as a float BGR tuple."""
    return (min(float(colour[0]) * factor, 255.0), min(float(colour[1]) * factor, 255.0), min(float(colour[2]) * factor, 255.0))


def _noise_field(rng: np.random.Generator, shape: tuple[int, int], blur_px: float) -> np.ndarray:
    """Zero-mean unit-std smooth noise float32 [shape] (blurred white noise, made at low resolution for speed)."""
    down = max(1.0, blur_px / 2.0)
    small = (max(int(shape[0] / down), 2), max(int(shape[1] / down), 2))
    field = rng.standard_normal(small).astype(np.float32)
    if blur_px / down > 0.3:
        field = cv2.GaussianBlur(field, (0, 0), blur_px / down)
    field = cv2.resize(field, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)
    return (field - field.mean()) / (field.std() + 1e-6)


# ----------------------------------------------------------------------------------------------------------------
# Cloth, skin and per-pixel shaded body parts
# ----------------------------------------------------------------------------------------------------------------

_TILE_N = 128
_TILE = _noise_field(np.random.default_rng(12345), (_TILE_N, _TILE_N), 2.0)
_TILE = ((_TILE - _TILE.min()) / (_TILE.max() - _TILE.min() + 1e-6)).astype(np.float32)
"""A 128² smooth-noise tile in 0..1 (sampled with wrap-around) for prints, denim grain and fold jitter."""
_TOP_PATTERNS = ("plain", "hstripes", "vstripes", "checks", "print")
_BOTTOM_PATTERNS = ("denim", "plain", "checks")
_PATTERN_ID = {name: k for k, name in enumerate(("plain", "hstripes", "vstripes", "checks", "print", "denim", "skin"))}


@dataclass(frozen=True)
class _Cloth:
    """A fabric: pattern id (see ``_PATTERN_ID``), second colour BGR float [3], repeat (metres), pattern strength,
    fold strength."""

    pattern: int
    second: np.ndarray
    period_m: float
    strength: float
    folds: float


def _cloths(look: StreetLook) -> tuple[_Cloth, _Cloth, _Cloth]:
    """(top, bottom, skin) fabrics of a look, drawn from a generator seeded by the look's colours (so scenes made
    before textures existed keep all their other random draws)."""
    key = tuple(look.top_bgr) + tuple(look.bottom_bgr) + tuple(look.skin_bgr) + tuple(look.hair_bgr)
    rng = np.random.default_rng([int(v) for v in key])
    top = np.asarray(look.top_bgr, np.float32)
    bottom = np.asarray(look.bottom_bgr, np.float32)

    def second(base: np.ndarray) -> np.ndarray:
        r = rng.random()
        if r < 0.35:  # light on dark or dark on light
            other = np.full(3, 225.0 if base.mean() < 120 else 35.0, np.float32)
        elif r < 0.7:
            other = np.asarray(_CLOTHES[int(rng.integers(len(_CLOTHES)))], np.float32)
        else:
            other = base * (0.55 if base.mean() > 90 else 1.9)
        return np.clip(other, 5, 250).astype(np.float32)

    top_kind = _TOP_PATTERNS[int(rng.choice(len(_TOP_PATTERNS), p=[0.3, 0.22, 0.1, 0.2, 0.18]))]
    top_c = _Cloth(_PATTERN_ID[top_kind], second(top), float(rng.uniform(0.025, 0.09)), float(rng.uniform(0.6, 1.0)),
                   float(rng.uniform(0.08, 0.18)))
    bottom_kind = _BOTTOM_PATTERNS[int(rng.choice(len(_BOTTOM_PATTERNS), p=[0.5, 0.4, 0.1]))]
    if bottom_kind == "denim":
        den = np.clip(bottom * 1.35 + 12.0, 5, 250).astype(np.float32)
        bottom_c = _Cloth(_PATTERN_ID["denim"], den, 0.03, 1.0, float(rng.uniform(0.12, 0.22)))
    else:
        bottom_c = _Cloth(_PATTERN_ID[bottom_kind], second(bottom) * 0.6 + bottom * 0.4, float(rng.uniform(0.04, 0.1)), 0.5,
                          float(rng.uniform(0.1, 0.2)))
    skin_c = _Cloth(_PATTERN_ID["skin"], np.asarray(look.skin_bgr, np.float32) * 0.8, 0.05, 0.0, 0.0)
    return top_c, bottom_c, skin_c


def _clamp(x, lo: float, hi: float):
    """np.clip without its Python overhead (many small arrays per frame); scalars pass through as floats."""
    if np.isscalar(x):
        return min(max(float(x), lo), hi)
    return np.minimum(np.maximum(x, lo), hi)


def _tile(u: np.ndarray, v: np.ndarray, texel_m: float) -> np.ndarray:
    iu = (u * (1.0 / texel_m)).astype(np.int32) & (_TILE_N - 1)
    iv = (v * (1.0 / texel_m)).astype(np.int32) & (_TILE_N - 1)
    return _TILE[iu, iv]


def _pattern(cloth: _Cloth, u: np.ndarray, v: np.ndarray, s: np.ndarray, m_per_px: float) -> np.ndarray | None:
    """Share of the second colour (float32, 0..1) at body coordinates u (metres along the part's axis), v (metres
    around it), s (-1..1 across its silhouette); None when plain. Stripe edges are as soft as a pixel and patterns
    finer than ~2.5 px fade to their mean (no aliasing shimmer on far people)."""
    kind = cloth.pattern
    if kind in (_PATTERN_ID["plain"], _PATTERN_ID["skin"]):
        return None
    period = cloth.period_m
    fade = float(_clamp((period / max(m_per_px, 1e-6) - 2.5) / 3.0, 0.0, 1.0)) * cloth.strength
    slope = period / (np.pi * max(m_per_px, 1e-6))

    def square(x: np.ndarray) -> np.ndarray:
        return _clamp(np.sin(x * (2 * np.pi / period)) * slope, -1.0, 1.0) * 0.5 + 0.5

    if kind == _PATTERN_ID["denim"]:  # grain, lighter worn middle of each leg, darker seams
        grain = _tile(u * 3.0 + v, v * 3.0, 0.004) if m_per_px < 0.01 else 0.5
        return _clamp(0.55 * (1.0 - np.abs(s)) ** 1.5 + 0.35 * (grain - 0.5) + 0.15 * (_tile(u, v, 0.02) - 0.5), 0.0, 1.0)
    if fade <= 0.0:
        return np.full(u.shape, 0.5 * cloth.strength, np.float32)
    if kind == _PATTERN_ID["hstripes"]:
        p = square(u)
    elif kind == _PATTERN_ID["vstripes"]:
        p = square(v)
    elif kind == _PATTERN_ID["checks"]:
        p = 0.5 * (square(u) + square(v))
    else:  # print: blobs from the noise tile
        p = _clamp((_tile(u, v, period / 6.0) - 0.55) * 5.0, 0.0, 1.0)
    return 0.5 + (p - 0.5) * fade


def _paint_shaded(image: np.ndarray, x0: int, y0: int, alpha: np.ndarray, s: np.ndarray, u: np.ndarray, v: np.ndarray,
                  base: np.ndarray, cloth: _Cloth, light: tuple[float, float, float], m_per_px: float,
                  edge: np.ndarray | None, fold_t: np.ndarray | None) -> None:
    """Blend a shaded, textured part into ``image`` at (x0, y0): alpha, s, u, v float32 [h, w] (see ``_pattern``);
    ``light`` = (ambient, across, toward): Lambert on a cylinder whose normal is (s, sqrt(1 - s²)) in the
    (across, toward-camera) plane; ``edge`` 0..1 darkens an outline; ``fold_t`` 0..1 along the part weights folds."""
    amb, lx, lz = light
    c = np.sqrt(_clamp(1.0 - s * s, 0.0, 1.0))
    shade = amb + np.maximum(lx * s + lz * c, 0.0)
    shade *= 0.76 + 0.24 * c  # limb edges turn away from the light and the camera
    fold_fade = _clamp((0.075 / max(m_per_px, 1e-6) - 2.5) / 3.0, 0.0, 1.0)  # folds finer than ~3 px: none
    if cloth.folds > 0 and fold_t is not None and fold_fade > 0:
        wobble = _tile(u, v, 0.03) * 4.0
        shade *= 1.0 - cloth.folds * fold_fade * np.maximum(np.sin(u * (2 * np.pi / 0.075) + 2.2 * s + wobble), 0.0) ** 2 * (0.35 + 0.65 * fold_t)
    if edge is not None:
        shade *= 1.0 - 0.45 * edge
    p = _pattern(cloth, u, v, s, m_per_px)
    if p is None:
        colour = base[None, None, :] * shade[..., None]
        if cloth.pattern == _PATTERN_ID["skin"]:  # a warm flush and a little pore-scale variation
            colour = colour * (1.0 + 0.05 * (_tile(u, v, 0.01)[..., None] - 0.5))
    else:
        colour = (base[None, None, :] * (1.0 - p[..., None]) + cloth.second[None, None, :] * p[..., None]) * shade[..., None]
    h, w = alpha.shape
    roi = image[y0: y0 + h, x0: x0 + w]
    a = alpha[..., None]
    roi[...] = np.minimum(roi * (1.0 - a) + colour * a, 255.0).astype(np.uint8)


def _paint_torso(canvas: "_Canvas", hull: np.ndarray, pa: np.ndarray, pb: np.ndarray, across_px: np.ndarray, half_px: float,
                 base: np.ndarray, cloth: _Cloth, light: tuple[float, float, float], length_m: float, half_m: float,
                 m_per_px: float) -> None:
    """The torso polygon (anti-aliased) shaded as a cylinder around the spine (shoulders ``pa`` → hips ``pb``, px)
    with ``cloth`` mapped along it; into the id buffer too."""
    image = canvas.image
    hgt, wid = image.shape[:2]
    x0, y0 = np.floor(hull.min(axis=0)).astype(int)
    x1, y1 = np.ceil(hull.max(axis=0)).astype(int) + 1
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, wid), min(y1, hgt)
    if x1 <= x0 or y1 <= y0:
        return
    cv2.fillConvexPoly(canvas.ids, np.round(hull * (_ID_SCALE * _SUB)).astype(np.int32), canvas.ident, cv2.LINE_8, _SHIFT)
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillConvexPoly(mask, np.round((hull - [x0, y0]) * _SUB).astype(np.int32), 255, cv2.LINE_AA, _SHIFT)
    alpha = mask.astype(np.float32) * (1.0 / 255.0)
    xs = np.arange(x0, x1, dtype=np.float32) - float(pa[0])
    ys = np.arange(y0, y1, dtype=np.float32) - float(pa[1])
    dx, dy = float(pb[0] - pa[0]), float(pb[1] - pa[1])
    l2 = dx * dx + dy * dy + 1e-6
    along = (xs[None, :] * dx + ys[:, None] * dy) / l2
    cross = (ys[:, None] * dx - xs[None, :] * dy) / np.sqrt(l2)
    sign = 1.0 if across_px[1] * dx - across_px[0] * dy >= 0 else -1.0
    s = _clamp(cross / max(half_px, 0.5), -1.0, 1.0) * sign
    u = along * length_m
    v = half_m * s * (1.0 + 0.57 * s * s)
    edge = _clamp((np.abs(s) - 0.88) / 0.12, 0.0, 1.0) * 0.6 if half_px > 4 else None
    _paint_shaded(image, x0, y0, alpha, s * 0.8, u, v, base, cloth, light, m_per_px, edge, _clamp(along, 0.0, 1.0) * 0.5)


def _paint_capsule(canvas: "_Canvas", pa: np.ndarray, pb: np.ndarray, ra: float, rb: float, base: np.ndarray, cloth: _Cloth,
                   light: tuple[float, float, float], across_sign: float, length_m: float, radius_m: float, u0_m: float,
                   m_per_px: float, folds: bool) -> None:
    """A tapered capsule (pixels a→b, radii ra, rb px) shaded per pixel with ``cloth`` mapped along its axis, with an
    anti-aliased outline, into the image; its silhouette also goes into the id buffer."""
    image = canvas.image
    hgt, wid = image.shape[:2]
    r = max(ra, rb)
    x0 = int(max(np.floor(min(pa[0], pb[0]) - r - 1), 0))
    y0 = int(max(np.floor(min(pa[1], pb[1]) - r - 1), 0))
    x1 = int(min(np.ceil(max(pa[0], pb[0]) + r + 2), wid))
    y1 = int(min(np.ceil(max(pa[1], pb[1]) + r + 2), hgt))
    if x1 <= x0 or y1 <= y0:
        return
    canvas.capsule_ids(pa, pb, ra, rb)
    xs = np.arange(x0, x1, dtype=np.float32) + 0.0 - float(pa[0])
    ys = np.arange(y0, y1, dtype=np.float32) + 0.0 - float(pa[1])
    dx, dy = float(pb[0] - pa[0]), float(pb[1] - pa[1])
    l2 = dx * dx + dy * dy
    length = np.sqrt(l2) + 1e-6
    along = (xs[None, :] * dx + ys[:, None] * dy) / (l2 + 1e-6)
    t = _clamp(along, 0.0, 1.0)
    cross = (ys[:, None] * dx - xs[None, :] * dy) / length
    px = xs[None, :] - t * dx
    py = ys[:, None] - t * dy
    dist = np.sqrt(px * px + py * py)
    rad = ra + (rb - ra) * t
    alpha = _clamp(rad - dist + 0.5, 0.0, 1.0)
    if not alpha.any():
        return
    s = _clamp(cross / np.maximum(rad, 0.5), -1.0, 1.0) * across_sign
    u = u0_m + along * length_m
    v = radius_m * s * (1.0 + 0.57 * s * s)  # ≈ arcsin: arc length round the limb
    edge = _clamp(dist - (rad - 1.1), 0.0, 1.0) if r > 4.0 else None  # no outline on thin limbs
    _paint_shaded(image, x0, y0, alpha, s, u, v, base, cloth, light, m_per_px, edge, t if folds else None)


# ----------------------------------------------------------------------------------------------------------------
# Textures
# ----------------------------------------------------------------------------------------------------------------

_GROUND_TEXEL_M = 0.04
_GROUND_LEVELS = ((1, 1), (1, 3), (2, 9), (3, 27), (6, 81))
"""Ground ripmap: (x, y) texel size of each level in base texels (anisotropic, as ground recedes mostly in y)."""
_FACADE_TEXEL_M = 0.05
_FACADE_LEVELS = ((1, 1), (4, 2), (16, 4))
"""Facade ripmap: (along-street, vertical) texel size per level in base texels."""


def _ground_texture(rng: np.random.Generator, layout: StreetLayout) -> tuple[np.ndarray, tuple[float, float]]:
    """uint8 [Ny, Nx, 3] ground texture (row v = y, column u = x, texel _GROUND_TEXEL_M) and its (x0, y0) origin."""
    t = _GROUND_TEXEL_M
    x0, x1 = layout.facade_x_m[0] - 3.0, layout.facade_x_m[1] + 3.0
    y0, y1 = layout.y_range_m[0] - 2.0, layout.y_range_m[1] + 14.0
    nx, ny = int(np.ceil((x1 - x0) / t)), int(np.ceil((y1 - y0) / t))
    xs = x0 + (np.arange(nx) + 0.5) * t
    ys = y0 + (np.arange(ny) + 0.5) * t
    kl, kr = layout.kerb_x_m
    fine = rng.standard_normal((ny, nx), dtype=np.float32)
    blotch = _noise_field(rng, (ny, nx), 25.0)
    # Asphalt.
    base_a = np.array([82.0, 84.0, 86.0]) * rng.uniform(0.85, 1.15)
    lum = 1.0 + 0.07 * blotch + 0.06 * fine
    tex = np.empty((ny, nx, 3), np.float32)
    road = (xs > kl) & (xs < kr)
    tex[:, :, :] = lum[..., None] * base_a.astype(np.float32)
    # Paving on sidewalks: tiles with per-tile colour and grout lines.
    tile = float(rng.uniform(0.3, 0.6))
    base_p = np.array([150.0, 155.0, 160.0]) * rng.uniform(0.75, 1.1) + rng.normal(0, 8, 3)
    table = (1.0 + 0.08 * rng.standard_normal((97, 89))).astype(np.float32)
    col_tile = np.floor((xs - kr) / tile).astype(int) % 89
    row_tile = np.floor(ys / tile).astype(int) % 97
    side = ~road
    tiles = table[row_tile[:, None], col_tile[None, side]]
    grout = (((xs[side] - kr) / tile) % 1.0 < 0.04)[None, :] | ((ys / tile) % 1.0 < 0.04)[:, None]
    pav = tiles * (1.0 + 0.04 * fine[:, side]) * np.where(grout, 0.72, 1.0)
    tex[:, side, :] = pav[..., None] * base_p.astype(np.float32)
    # Kerb stones and gutter.
    for kerb, sign in ((kl, -1.0), (kr, 1.0)):
        stone = (sign * (xs - kerb) >= 0) & (sign * (xs - kerb) < 0.16)
        tex[:, stone, :] = (1.0 + 0.05 * fine[:, stone])[..., None] * np.float32(175.0)
        gutter = (sign * (kerb - xs) >= 0) & (sign * (kerb - xs) < 0.3)
        tex[:, gutter, :] *= 0.8
        edge = (sign * (kerb - xs) >= 0) & (sign * (kerb - xs) < 0.05)
        tex[:, edge, :] *= 0.55
    # Markings (worn).
    paint = np.float32(205.0)
    wear = np.clip(0.75 + 0.35 * _noise_field(rng, (ny, nx), 4.0), 0.2, 1.0)

    def mark(mask_x: np.ndarray, mask_y: np.ndarray) -> None:
        region = mask_y[:, None] & mask_x[None, :]
        w = wear[region][:, None]
        tex[region] = tex[region] * (1 - w) + paint * w

    dash = (ys % 9.0) < 3.0
    if layout.two_way:
        mark(np.abs(xs - (-1.6 - rng.uniform(0.0, 0.3))) < 0.07, dash)
    for kerb, sign, parked in ((kl, 1.0, any(o.kind == "car" and o.corners_m[:, 0].mean() < 0 for o in layout.objects)),
                               (kr, -1.0, any(o.kind == "car" and o.corners_m[:, 0].mean() > 0 for o in layout.objects))):
        edge_x = kerb + sign * (2.15 if parked else 0.35)
        mark(np.abs(xs - edge_x) < 0.06, (ys % 6.0) < 4.5 if parked else np.ones_like(ys, bool))
    if layout.crossing_y_m is not None:
        cy = layout.crossing_y_m
        in_road = road & ((((xs - kl) % 1.0) < 0.5))
        mark(in_road, (ys > cy) & (ys < cy + 4.0))
        mark((xs > -1.6) & (xs < kr - 0.3), (ys > cy - 2.3) & (ys < cy - 1.9))
    # Manholes and patches.
    for _ in range(int(rng.integers(2, 7))):
        mx, my = rng.uniform(kl + 0.5, kr - 0.5), rng.uniform(y0, y1)
        cv2.circle(tex, (int((mx - x0) / t), int((my - y0) / t)), int(0.32 / t), (55.0, 56.0, 58.0), -1, cv2.LINE_AA)
    for _ in range(int(rng.integers(1, 5))):
        px, py = rng.uniform(kl, kr), rng.uniform(y0, y1)
        w, h = rng.uniform(0.5, 2.5), rng.uniform(1.0, 6.0)
        p0 = (int((px - x0) / t), int((py - y0) / t))
        p1 = (int((px + w - x0) / t), int((py + h - y0) / t))
        cv2.rectangle(tex, p0, p1, tuple(float(v) for v in base_a * rng.uniform(0.88, 0.96)), -1)
    return np.clip(tex, 0, 255).astype(np.uint8), (x0, y0)


def _ripmap(texture: np.ndarray, levels: tuple[tuple[int, int], ...]) -> list[np.ndarray]:
    """Area-averaged levels of ``texture``, level k shrunk by levels[k] = (columns factor, rows factor)."""
    h, w = texture.shape[:2]
    out = []
    for fu, fv in levels:
        if fu == 1 and fv == 1:
            out.append(texture)
        else:
            out.append(cv2.resize(texture, (max(w // fu, 2), max(h // fv, 2)), interpolation=cv2.INTER_AREA))
    return out


def _facade_texture(rng: np.random.Generator, length_m: float, light: str, hedge: bool) -> np.ndarray:
    """uint8 BGRA [Nz, Nu, 4] facade (column u along the street, row v from the top at 20 m down to the ground)."""
    t = _FACADE_TEXEL_M
    top_m = 20.0
    nu, nz = int(np.ceil(length_m / t)), int(top_m / t)
    tex = np.zeros((nz, nu, 4), np.uint8)
    row = lambda z: int(np.clip((top_m - z) / t, 0, nz))  # noqa: E731
    col = lambda u: int(np.clip(u / t, 0, nu))  # noqa: E731
    grime = _noise_field(rng, (nz, nu), 20.0)
    if hedge:
        green = np.array([40.0, 95.0, 60.0]) * rng.uniform(0.7, 1.2)
        leaves = 1.0 + 0.25 * _noise_field(rng, (nz, nu), 1.5) + 0.15 * grime
        tex[:, :, :3] = np.clip(leaves[..., None] * green, 0, 255).astype(np.uint8)
        height = 1.1 + 0.25 * _noise_field(rng, (1, nu), 8.0)[0]
        zs = top_m - (np.arange(nz) + 0.5) * t
        tex[:, :, 3] = np.where(zs[:, None] < height[None, :], 255, 0).astype(np.uint8)
        return tex
    walls = ((170, 190, 215), (120, 130, 160), (70, 90, 150), (200, 200, 200), (140, 150, 150), (90, 110, 120), (180, 210, 230))
    signs = ((40, 40, 200), (160, 80, 20), (40, 140, 40), (40, 200, 230), (230, 230, 230), (30, 30, 30))
    u = 0.0
    dusk = light == "dusk"
    while u < length_m:
        width = float(rng.uniform(7.0, 22.0))
        a, b = col(u), col(u + width)
        storey = float(rng.uniform(2.9, 3.5))
        ground = float(rng.uniform(3.4, 4.4))
        floors = int(rng.integers(1, 5))
        height = min(ground + floors * storey + rng.uniform(0.3, 1.2), top_m - 0.1)
        wall = np.asarray(walls[int(rng.integers(len(walls)))], float) * rng.uniform(0.8, 1.1)
        region = tex[row(height):, a:b]
        shade = 1.0 + 0.08 * grime[row(height):, a:b]
        region[..., :3] = np.clip(shade[..., None] * wall, 0, 255).astype(np.uint8)
        region[..., 3] = 255
        tex[row(height): row(height) + 4, a:b, :3] = (wall * 0.6).astype(np.uint8)  # cornice
        glass = np.array([95.0, 80.0, 65.0]) * rng.uniform(0.7, 1.1)
        win_w, win_h = float(rng.uniform(0.9, 1.4)), float(rng.uniform(1.3, 1.7))
        pitch = float(rng.uniform(2.3, 3.4))
        for f in range(floors):
            z0 = ground + f * storey + 0.9
            w0 = u + (width - pitch * int(width / pitch)) / 2 + (pitch - win_w) / 2
            while w0 + win_w < u + width - 0.3:
                lit = dusk and rng.random() < 0.35
                colour = (120, 200, 240) if lit else tuple(int(v) for v in glass * rng.uniform(0.8, 1.2))
                tex[row(z0 + win_h + 0.08): row(z0 - 0.08), col(w0 - 0.08): col(w0 + win_w + 0.08), :3] = (wall * 0.7).astype(np.uint8)
                tex[row(z0 + win_h): row(z0), col(w0): col(w0 + win_w), :3] = colour
                tex[row(z0 + win_h): row(z0 + win_h * 0.55), col(w0): col(w0 + win_w), :3] = (
                    np.asarray(colour, float) * 1.15).clip(0, 255).astype(np.uint8)
                w0 += pitch
        # Ground floor: shop window(s) with a sign above, or doors and small windows.
        if rng.random() < 0.65:
            sx0, sx1 = u + 0.5, u + width - 0.5
            door = float(rng.uniform(sx0 + 0.5, sx1 - 1.5))
            shop = np.array([70.0, 60.0, 50.0]) * rng.uniform(0.7, 1.3)
            if dusk:
                shop = np.array([150.0, 200.0, 230.0])
            tex[row(ground - 0.6): row(0.4), col(sx0): col(sx1), :3] = shop.astype(np.uint8)
            tex[row(ground - 0.6): row(0.4), col(sx0): col(sx1), :3] = np.clip(
                tex[row(ground - 0.6): row(0.4), col(sx0): col(sx1), :3] * (1 + 0.15 * grime[row(ground - 0.6): row(0.4), col(sx0): col(sx1), None]), 0, 255
            ).astype(np.uint8)
            tex[row(2.2): nz, col(door): col(door + 1.0), :3] = (shop * 0.5).astype(np.uint8)
            sign = np.asarray(signs[int(rng.integers(len(signs)))], float)
            tex[row(ground - 0.05): row(ground - 0.55), col(sx0): col(sx1), :3] = sign.astype(np.uint8)
            letters = int((sx1 - sx0) / 0.35)
            ink = (255 - sign).astype(np.uint8) if sign.mean() < 200 else np.array([30, 30, 30], np.uint8)
            c0 = sx0 + rng.uniform(0.2, 1.0)
            for k in range(min(letters, int(rng.integers(4, 14)))):
                lx = c0 + k * 0.32
                if lx + 0.22 > sx1:
                    break
                tex[row(ground - 0.14): row(ground - 0.46), col(lx): col(lx + float(rng.uniform(0.12, 0.24))), :3] = ink
        else:
            for k in range(int(width / 3.0)):
                dx = u + 1.0 + k * 3.0
                if rng.random() < 0.3:
                    tex[row(2.3): nz, col(dx): col(dx + 1.1), :3] = (wall * 0.35).astype(np.uint8)
                else:
                    tex[row(2.4): row(1.0), col(dx): col(dx + 1.1), :3] = glass.astype(np.uint8)
        tex[row(0.35):, a:b, :3] = (wall * 0.55).astype(np.uint8)  # plinth
        if b - a > 2:
            tex[:, a: a + 2, :3] = (tex[:, a: a + 2, :3] * 0.6).astype(np.uint8)
        u += width + (float(rng.uniform(0.0, 3.0)) if rng.random() < 0.15 else 0.0)
    return tex


# ----------------------------------------------------------------------------------------------------------------
# Renderer
# ----------------------------------------------------------------------------------------------------------------

_CAR_PAINTS = ((30, 30, 30), (200, 200, 200), (235, 235, 235), (40, 40, 160), (130, 80, 30), (110, 110, 115), (60, 70, 40), (20, 40, 90))

# (from joint, to joint, radius at start, radius at end as fractions of height, part)
_LIMBS: tuple[tuple[str, str, float, float, str], ...] = (
    ("l_hip", "l_knee", 0.052, 0.033, "bottom"),
    ("l_knee", "l_ankle", 0.031, 0.021, "bottom"),
    ("r_hip", "r_knee", 0.052, 0.033, "bottom"),
    ("r_knee", "r_ankle", 0.031, 0.021, "bottom"),
    ("l_shoulder", "l_elbow", 0.030, 0.024, "top"),
    ("l_elbow", "l_hand", 0.023, 0.018, "sleeve"),
    ("r_shoulder", "r_elbow", 0.030, 0.024, "top"),
    ("r_elbow", "r_hand", 0.023, 0.018, "sleeve"),
)
_RING14 = np.stack([np.cos(np.linspace(0, 2 * np.pi, 14, endpoint=False)), np.sin(np.linspace(0, 2 * np.pi, 14, endpoint=False))], -1)
_RING8 = _RING14[::2] * 1.0
_SHADOW_SEGMENTS = (
    ("neck", "pelvis", 0.08), ("l_hip", "l_knee", 0.04), ("l_knee", "l_ankle", 0.03), ("r_hip", "r_knee", 0.04),
    ("r_knee", "r_ankle", 0.03), ("l_shoulder", "l_elbow", 0.025), ("l_elbow", "l_hand", 0.02),
    ("r_shoulder", "r_elbow", 0.025), ("r_elbow", "r_hand", 0.02), ("l_shoulder", "r_shoulder", 0.04),
    ("neck", "head", 0.05),
)


@dataclass
class _Part:
    kind: str  # "box", "quad", "disc", "sphere"
    points: np.ndarray  # box: [8, 3]; quad: [4, 3]; disc: centre [3]; sphere: centre [3]
    colour: tuple[int, int, int]
    normal: np.ndarray | None = None
    radius: float = 0.0


@dataclass
class _Mesh:
    """An object flattened for fast per-frame drawing: all polygon vertices, per-polygon culling data and colour
    (lighting is static, so face colours are shaded once), spheres, and its static ground shadow polygons."""

    points: np.ndarray  # [N, 3] world
    polys: list[np.ndarray]  # vertex indices into points, painting order
    normals: np.ndarray  # [M, 3] outward normals (zero = never culled)
    centres: np.ndarray  # [M, 3]
    colours: list[tuple[float, float, float]]
    detail: np.ndarray  # [M] bool: small features (wheels, lights) skipped when the object is tiny on screen
    spheres: list[tuple[np.ndarray, float, tuple[float, float, float], tuple[float, float, float]]]
    shadows: list[tuple[np.ndarray, int]]  # (ground polygon [K, 2] metres, strength 0..255)


def _object_parts(rng: np.random.Generator, obj: StreetObject) -> list[_Part]:
    """The shaded pieces an object is drawn from (world metres), in painting order within the object."""
    c = obj.corners_m
    ex, ey, ez = c[1] - c[0], c[2] - c[0], c[4] - c[0]
    at = lambda fx, fy, fz: c[0] + fx * ex + fy * ey + fz * ez  # noqa: E731
    sub = lambda f0, f1: np.array([at(f0[0] + (f1[0] - f0[0]) * ((i >> 0) & 1), f0[1] + (f1[1] - f0[1]) * ((i >> 1) & 1),  # noqa: E731
                                      f0[2] + (f1[2] - f0[2]) * ((i >> 2) & 1)) for i in range(8)])
    height = float(np.linalg.norm(ez))
    if obj.kind == "car":
        paint = _CAR_PAINTS[int(rng.integers(len(_CAR_PAINTS)))]
        wheel_r = 0.32
        parts = [_Part("box", sub((0, 0, 0.12 / height), (1, 1, 0.62)), paint)]
        cab0, cab1 = rng.uniform(0.12, 0.25), rng.uniform(0.72, 0.85)
        cabin = sub((0.07, cab0, 0.62), (0.93, cab1, 1.0))
        parts.append(_Part("box", cabin, (70, 60, 55)))
        parts.append(_Part("box", sub((0.1, cab0 + 0.03, 0.97), (0.9, cab1 - 0.03, 1.0)), paint))  # roof
        ny = ey / np.linalg.norm(ey)
        nx = ex / np.linalg.norm(ex)
        for fy in (0.18, 0.82):
            for fx, sgn in ((0.0, -1.0), (1.0, 1.0)):
                centre = at(fx, fy, wheel_r / height) + sgn * nx * 0.01
                parts.append(_Part("disc", centre, (25, 25, 28), normal=sgn * nx, radius=wheel_r))
                parts.append(_Part("disc", centre + sgn * nx * 0.005, (120, 120, 125), normal=sgn * nx, radius=0.15))
        for fy, sgn, colour in ((0.0, -1.0, (30, 30, 190)), (1.0, 1.0, (200, 220, 230))):  # tail / head lights
            for f0, f1 in ((0.05, 0.22), (0.78, 0.95)):
                quad = np.array([at(f0, fy, 0.45), at(f1, fy, 0.45), at(f1, fy, 0.55), at(f0, fy, 0.55)]) + sgn * ny * 0.01
                parts.append(_Part("quad", quad, colour, normal=sgn * ny))
        plate = np.array([at(0.38, 0, 0.3), at(0.62, 0, 0.3), at(0.62, 0, 0.38), at(0.38, 0, 0.38)]) - ny * 0.01
        parts.append(_Part("quad", plate, (230, 230, 230), normal=-ny))
        return parts
    if obj.kind == "pole":
        grey = (int(rng.integers(60, 110)),) * 3
        parts = [_Part("box", c, grey)]  # type: ignore[arg-type]
        top = at(0.5, 0.5, 1.0)
        arm = sub((0.3, 0.3, 0.97), (0.7, 0.7, 1.0))
        arm[[1, 3, 5, 7]] += np.array([1.0, 0, 0]) * (-1.2 if top[0] > 0 else 1.2)
        parts.append(_Part("box", arm, grey))  # type: ignore[arg-type]
        return parts
    if obj.kind == "tree":
        radius = 0.28 * height
        trunk = sub((0, 0, 0), (1, 1, (height - 1.2 * radius) / height))
        green = np.array([40.0, 100.0, 55.0]) * rng.uniform(0.7, 1.2)
        parts = [_Part("box", trunk, (40, 60, 80))]
        centre = at(0.5, 0.5, 1.0) - np.array([0, 0, radius])
        parts.append(_Part("sphere", centre, tuple(int(v) for v in green), radius=radius))  # type: ignore[arg-type]
        for _ in range(3):
            offset = rng.normal(0, 0.35 * radius, 3)
            parts.append(_Part("sphere", centre + offset, tuple(int(v) for v in green * rng.uniform(0.8, 1.25)), radius=0.55 * radius))  # type: ignore[arg-type]
        return parts
    if obj.kind == "sign":
        pole = sub((0.3, 0.45, 0), (0.7, 0.55, 0.98))
        plate = sub((0, 0, 0.75), (1, 1, 1.0))
        colour = ((160, 80, 20), (40, 40, 200), (230, 230, 230), (40, 200, 230))[int(rng.integers(4))]
        return [_Part("box", pole, (150, 150, 150)), _Part("box", plate, colour)]
    if obj.kind == "bench":
        wood = (40, 80, 120) if rng.random() < 0.6 else (60, 60, 60)
        outer = 0.0 if at(0, 0, 0)[0] < at(1, 0, 0)[0] and abs(at(0, 0, 0)[0]) > abs(at(1, 0, 0)[0]) else 1.0
        back = sub((outer, 0, 0.5), (outer + (0.15 if outer == 0 else -0.15), 1, 1.0))
        return [
            _Part("box", sub((0.1, 0.05, 0), (0.9, 0.12, 0.47)), (40, 40, 40)),
            _Part("box", sub((0.1, 0.88, 0), (0.9, 0.95, 0.47)), (40, 40, 40)),
            _Part("box", sub((0, 0, 0.47), (1, 1, 0.55)), wood),
            _Part("box", back, wood),
        ]
    colour = ((40, 70, 40), (70, 70, 70), (30, 90, 140))[int(rng.integers(3))]
    return [_Part("box", c, colour), _Part("box", sub((-0.04, -0.04, 0.92), (1.04, 1.04, 1.0)), (30, 30, 30))]


class StreetRenderer:
    """Draws the frames of one street scene through a moving dashcam.

    Args:
        rng: randomness of textures, exposure drift, noise and codec quality.
        camera: the scene's dashcam (size, intrinsics, per-frame pose and speed).
        layout: the street.
        frame_count: frames that will be rendered (length of the exposure-drift curve).
        fps: frame rate (for the drift curve and the exposure time of the motion blur).
    """

    def __init__(self, rng: np.random.Generator, camera: StreetCamera, layout: StreetLayout, frame_count: int, fps: float) -> None:
        self.camera = camera
        self.layout = layout
        self.rng = rng
        self.fps = fps
        w, h = camera.width_px, camera.height_px
        self.size = (w, h)
        self._focal = np.array([camera.fx_px, camera.fy_px])
        self._centre = np.array([camera.cx_px, camera.cy_px])
        zenith, horizon, tint, gain, shadow, noise_range = _LIGHT_STYLE[layout.light]
        self.shadow_strength = shadow
        self.sun = np.asarray(layout.sun_direction, float) / np.linalg.norm(layout.sun_direction)
        # Ground ripmap and its texel-to-metre maps.
        ground, (gx0, gy0) = _ground_texture(rng, layout)
        self.ground_levels = _ripmap(ground, _GROUND_LEVELS)
        self.ground_maps = [
            np.array([[fu * _GROUND_TEXEL_M, 0.0, gx0], [0.0, fv * _GROUND_TEXEL_M, gy0], [0.0, 0.0, 1.0]])
            @ np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5], [0.0, 0.0, 1.0]])
            for fu, fv in _GROUND_LEVELS
        ]
        self.ground_texel = [(fu * _GROUND_TEXEL_M, fv * _GROUND_TEXEL_M) for fu, fv in _GROUND_LEVELS]
        # Facades (vertical planes x = facade_x) and a backdrop across the far end of the street.
        y0, y1 = layout.y_range_m[0] - 2.0, layout.y_range_m[1] + 10.0
        self.facades = []
        for side in (0, 1):
            tex = _facade_texture(rng, y1 - y0, layout.light, hedge=not layout.facade_sides[side])
            lit = self._lambert(np.array([1.0 if side == 0 else -1.0, 0.0, 0.0])) / 0.85  # sunny or shaded side
            tex[..., :3] = np.clip(tex[..., :3] * lit, 0, 255).astype(np.uint8)
            self.facades.append((layout.facade_x_m[side], _ripmap(tex, _FACADE_LEVELS)))
        self.facade_y = (y0, y1)
        self.backdrop_y = y1
        span = (layout.facade_x_m[0] - 40.0, layout.facade_x_m[1] + 40.0)
        back = _facade_texture(rng, span[1] - span[0], layout.light, hedge=False)
        back = cv2.resize(back, (back.shape[1] // 4, back.shape[0] // 2), interpolation=cv2.INTER_AREA)
        self.backdrop = (span, back)
        # Objects.
        self.object_meshes = [self._mesh(_object_parts(rng, o), o) for o in layout.objects]
        self.object_corners = np.stack([o.corners_m for o in layout.objects]) if layout.objects else np.zeros((0, 8, 3))
        # Sky strip: index (row - horizon + h) gives the colour, 3h rows.
        rows = np.arange(3 * h) - 2 * h  # rows relative to the horizon (negative = above)
        t = np.clip(-rows / (0.9 * h), 0.0, 1.0) ** 0.7
        strip = np.asarray(horizon, float)[None] * (1 - t[:, None]) + np.asarray(zenith, float)[None] * t[:, None]
        self.sky_strip = np.clip(strip, 0, 255).astype(np.uint8)
        # Light: vignette × tint (uint8, max 255) and the per-frame gain that multiplies it.
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - w / 2) / (w / 2)) ** 2 * 0.6 + ((yy - h / 2) / (h / 2)) ** 2 * 0.4
        vignette = 1.0 - float(rng.uniform(0.12, 0.4)) * r2
        tint_v = np.asarray(tint, np.float32) * rng.uniform(0.96, 1.04, 3).astype(np.float32)
        vmap = vignette[..., None] * tint_v[None, None, :]
        self.vmap_peak = float(vmap.max())
        self.vmap = np.clip(255.0 * vmap / self.vmap_peak, 0, 255).astype(np.uint8)
        count = max(frame_count, 2)
        drift = smooth_noise(rng, count, 1.0 / fps, 0.08, 0.035) + np.linspace(0.0, rng.uniform(-0.06, 0.06), count)
        self.gain = gain * float(rng.uniform(0.93, 1.07)) * (1.0 + drift)
        # Sensor noise bank (luma-heavy, with some chroma), cropped at a random offset per frame.
        std = float(rng.uniform(*noise_range))
        luma = rng.standard_normal((h + 32, w + 32, 1), dtype=np.float32) * std
        chroma = rng.standard_normal((h + 32, w + 32, 3), dtype=np.float32) * (0.45 * std)
        self.noise_bank = np.clip(128.0 + luma + chroma, 0, 255).astype(np.uint8)
        self.jpeg_quality = int(rng.integers(25, 76))
        self.exposure_s = float(rng.uniform(0.3, 0.8)) / fps * (1.6 if layout.light == "dusk" else 1.0)

    # -- background -------------------------------------------------------------------------------------------

    def _horizon_rows(self, frame: int) -> tuple[float, float, float]:
        """(row of the horizon at x = 0, at x = W, at the centre) for ``frame``; +inf/-inf when undefined."""
        inv = np.linalg.inv(self.camera.ground_homography(frame))
        line = inv[2]
        w = self.size[0]
        if abs(line[1]) < 1e-12:
            return (-np.inf, -np.inf, -np.inf)
        return tuple(float(-(line[0] * u + line[2]) / line[1]) for u in (0.0, float(w), w / 2.0))  # type: ignore[return-value]

    def _draw_sky(self, image: np.ndarray, horizon_row: float) -> None:
        w, h = self.size
        start = int(np.clip(2 * h - round(horizon_row), 0, h * 2))
        cv2.resize(self.sky_strip[start: start + h][:, None, :], (w, h), dst=image, interpolation=cv2.INTER_NEAREST)

    def _draw_ground(self, image: np.ndarray, frame: int, first_row: int) -> None:
        w, h = self.size
        if first_row >= h:
            return
        hom = self.camera.ground_homography(frame)
        inv = np.linalg.inv(hom)
        rows = np.arange(first_row, h, 4, dtype=float)
        cx = self.camera.cx_px
        pts = np.stack([np.full_like(rows, cx), rows, np.ones_like(rows)])
        g0 = inv @ pts
        g1 = inv @ (pts + np.array([[0.0], [1.0], [0.0]]))
        g2 = inv @ (pts + np.array([[1.0], [0.0], [0.0]]))
        g0, g1, g2 = g0[:2] / g0[2], g1[:2] / g1[2], g2[:2] / g2[2]
        foot_y = np.linalg.norm(g1 - g0, axis=0)
        foot_x = np.linalg.norm(g2 - g0, axis=0)
        level = np.zeros(len(rows), int)
        for k, (tx, ty) in enumerate(self.ground_texel):
            level = np.where(((ty <= 1.5 * foot_y) & (tx <= 3.0 * foot_x)) | (k == 0), k, level)
        level = np.maximum.accumulate(level[::-1])[::-1]  # coarser never below finer
        start = first_row
        for k in range(len(self.ground_texel) - 1, -1, -1):
            sel = np.nonzero(level == k)[0]
            if len(sel) == 0:
                continue
            end = int(min(h, rows[sel[-1]] + 4))
            if end <= start:
                continue
            shift = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -start], [0.0, 0.0, 1.0]])
            m = shift @ hom @ self.ground_maps[k]
            band = image[start:end]
            cv2.warpPerspective(self.ground_levels[k], m, (w, end - start), dst=band, flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_TRANSPARENT)
            start = end

    def _warp_plane(self, image: np.ndarray, frame: int, tex: np.ndarray, origin: np.ndarray, du: np.ndarray,
                    dv: np.ndarray, corners_world: np.ndarray, scale: float = 0.5) -> None:
        """Paint BGRA ``tex`` (alpha > 127 = opaque) mapped to the world plane p = origin + u·du + v·dv (texel u, v)
        inside the world polygon ``corners_world`` [4, 3], clipped to the near plane.

        The texture should cover just that polygon: outside it the warp reads a transparent border, so a polygon
        mask is only needed where clipping cut the polygon (mirrored points behind the camera). The warp runs at
        ``scale`` of the frame resolution and is upsampled (background planes are soft anyway).
        """
        cam = self.camera
        corners_cam = cam.to_camera(frame, corners_world)
        clipped = bool(np.any(corners_cam[:, 2] < NEAR_M))
        poly = _clip_near(corners_cam) if clipped else corners_cam
        if len(poly) < 3:
            return
        px = self._project_cam(poly)
        w, h = self.size
        x0, y0 = np.floor(px.min(axis=0)).astype(int)
        x1, y1 = np.ceil(px.max(axis=0)).astype(int) + 1
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
        if x1 - x0 < 2 or y1 - y0 < 2:
            return
        rot, centre = cam.world_to_camera[frame], cam.position_m[frame]
        hom = cam.intrinsics @ np.stack([rot @ du, rot @ dv, rot @ (origin - centre)], axis=1)
        sw, sh = max(int(np.ceil((x1 - x0) * scale)), 1), max(int(np.ceil((y1 - y0) * scale)), 1)
        shift = np.array([[scale, 0.0, -x0 * scale], [0.0, scale, -y0 * scale], [0.0, 0.0, 1.0]])
        small = cv2.warpPerspective(tex, shift @ hom, (sw, sh), flags=cv2.INTER_LINEAR,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0, 0))
        warped = cv2.resize(small, (x1 - x0, y1 - y0), interpolation=cv2.INTER_LINEAR) if scale != 1.0 else small
        _, mask = cv2.threshold(cv2.extractChannel(warped, 3), 127, 255, cv2.THRESH_BINARY)
        if clipped:
            poly_mask = np.zeros_like(mask)
            cv2.fillConvexPoly(poly_mask, np.round((px - [x0, y0]) * _SUB).astype(np.int32), 255, cv2.LINE_8, _SHIFT)
            cv2.bitwise_and(mask, poly_mask, dst=mask)
        cv2.copyTo(cv2.cvtColor(warped, cv2.COLOR_BGRA2BGR), mask, image[y0:y1, x0:x1])

    def _draw_facades(self, image: np.ndarray, frame: int) -> None:
        cam_y = float(self.camera.position_m[frame, 1])
        cam_x = float(self.camera.position_m[frame, 0])
        f = self.camera.fx_px
        y0, y1 = self.facade_y
        (sx0, sx1), back = self.backdrop
        t_u = (sx1 - sx0) / back.shape[1]
        t_v = 20.0 / back.shape[0]
        yb = self.backdrop_y
        corners = np.array([[sx0, yb, 0.0], [sx1, yb, 0.0], [sx1, yb, 20.0], [sx0, yb, 20.0]])
        self._warp_plane(image, frame, back, np.array([sx0, yb, 20.0]), np.array([t_u, 0.0, 0.0]), np.array([0.0, 0.0, -t_v]), corners)
        for x, levels in self.facades:
            lateral = max(abs(x - cam_x), 1.0)
            b1 = cam_y + np.sqrt(1.5 * _FACADE_TEXEL_M * f * lateral)
            b2 = cam_y + np.sqrt(1.5 * 4 * _FACADE_TEXEL_M * f * lateral)
            first = max(y0, cam_y + 0.5 * lateral)  # nearer facade is outside any dashcam's field of view
            for a, b, k in ((b2, y1, 2), (b1, b2, 1), (first, b1, 0)):
                a, b = max(a, first), min(b, y1)
                if b - a < 0.05:
                    continue
                fu, fv = _FACADE_LEVELS[k]
                tu = fu * _FACADE_TEXEL_M
                tex = levels[k]
                c0 = max(int(np.floor((a - y0) / tu)), 0)
                c1 = min(int(np.ceil((b - y0) / tu)) + 1, tex.shape[1])
                if c1 - c0 < 2:
                    continue
                top = tex.shape[0] * fv * _FACADE_TEXEL_M
                origin = np.array([x, y0 + c0 * tu, top])
                du = np.array([0.0, tu, 0.0])
                dv = np.array([0.0, 0.0, -fv * _FACADE_TEXEL_M])
                corners = np.array([[x, a, 0.0], [x, b, 0.0], [x, b, top], [x, a, top]])
                self._warp_plane(image, frame, np.ascontiguousarray(tex[:, c0:c1]), origin, du, dv, corners)

    # -- shadows ----------------------------------------------------------------------------------------------

    def _fill_ground_polys(self, buf: np.ndarray, scale: float, frame: int, polys: list[np.ndarray], values: list[int]) -> None:
        """Fill convex ground polygons (each [K, 2] metres, z = 0) into ``buf`` (pixels × ``scale``), clipped."""
        if not polys:
            return
        lengths = [len(q) for q in polys]
        flat = np.concatenate(polys)
        pts = np.concatenate([flat, np.zeros((len(flat), 1))], axis=1)
        cam = self.camera.to_camera(frame, pts)
        z = cam[:, 2]
        px = self._project_cam(np.where(z[:, None] > 0.5, cam, [0.0, 0.0, 1.0])) * (scale * _SUB)
        start = 0
        for n, value in zip(lengths, values):
            sl = slice(start, start + n)
            start += n
            if z[sl].min() > 0.5:
                cv2.fillConvexPoly(buf, np.round(px[sl]).astype(np.int32), value, cv2.LINE_8, _SHIFT)
            elif z[sl].max() > 0.5:
                clipped = _clip_near(cam[sl], 0.5)
                if len(clipped) >= 3:
                    cv2.fillConvexPoly(buf, np.round(self._project_cam(clipped) * (scale * _SUB)).astype(np.int32), value, cv2.LINE_8, _SHIFT)

    def _draw_shadows(self, image: np.ndarray, frame: int, people: list[tuple[int, np.ndarray, float]]) -> None:
        """Darken the ground under objects and people: contact shadows always, sun-cast ones unless overcast."""
        w, h = self.size
        s = 0.5
        buf = np.zeros((int(h * s), int(w * s)), np.uint8)
        cast = self.shadow_strength > 0 and self.sun[2] > 0.03
        sun = self.sun
        cam_y = float(self.camera.position_m[frame, 1])
        polys: list[np.ndarray] = []
        values: list[int] = []
        for mesh, corners in zip(self.object_meshes, self.object_corners):
            if np.min(corners[:, 1]) > cam_y + 90 or np.max(corners[:, 1]) < cam_y - 2:
                continue
            polys += [q for q, _ in mesh.shadows]
            values += [v for _, v in mesh.shadows]
        ring = _RING14
        for _, joints, height in people:
            k = height / 1.75
            feet = 0.5 * (joints[J["l_ankle"], :2] + joints[J["r_ankle"], :2])
            polys.append(feet + ring * np.array([0.22, 0.16]) * k + 0.5 * (joints[J["pelvis"], :2] - feet))
            values.append(140)
            for ankle in ("l_ankle", "r_ankle"):  # dark contact under each shoe that is on the ground
                if joints[J[ankle], 2] < 0.16 * k:
                    polys.append(joints[J[ankle], :2] + ring * 0.11 * k)
                    values.append(235)
            if not cast:
                continue
            ground = joints[:, :2] - (joints[:, 2:3] / sun[2]) * sun[:2]
            for a, b, r in _SHADOW_SEGMENTS:
                pa, pb = ground[J[a]], ground[J[b]]
                d = pb - pa
                n = np.array([-d[1], d[0]]) / (np.linalg.norm(d) + 1e-9) * r * k
                polys += [np.array([pa + n, pb + n, pb - n, pa - n]), pb + _RING8 * r * k]
                values += [255, 255]
            polys.append(ground[J["head"]] + ring * 0.09 * k)
            values.append(255)
        self._fill_ground_polys(buf, s, frame, polys, values)
        x, y, bw, bh = cv2.boundingRect(buf)
        if bw == 0 or bh == 0:
            return
        pad = 8
        x0, y0 = max(x - pad, 0), max(y - pad, 0)
        x1, y1 = min(x + bw + pad, buf.shape[1]), min(y + bh + pad, buf.shape[0])
        sigma = 1.2 + (3.0 if self.layout.light in ("overcast", "dusk") else 0.0)
        soft = cv2.GaussianBlur(buf[y0:y1, x0:x1], (0, 0), sigma)
        X0, Y0, X1, Y1 = int(x0 / s), int(y0 / s), min(int(x1 / s), w), min(int(y1 / s), h)
        big = cv2.resize(soft, (X1 - X0, Y1 - Y0), interpolation=cv2.INTER_LINEAR)
        strength = max(self.shadow_strength, 0.35)
        # Sky-lit shadows: blue darkens least. factor = 255 - strength_c * mask, per channel.
        factor = cv2.merge([cv2.addWeighted(big, -strength * c, big, 0.0, 255.0) for c in (0.8, 0.9, 1.0)])
        region = image[Y0:Y1, X0:X1]
        cv2.multiply(region, factor, dst=region, scale=1.0 / 255.0)

    # -- objects ----------------------------------------------------------------------------------------------

    def _lambert(self, normal: np.ndarray) -> float:
        if self.layout.light == "overcast":
            return 0.72 + 0.2 * max(normal[2], 0.0) + 0.05 * normal[0]
        return 0.55 + 0.55 * max(float(normal @ self.sun), 0.0) * (0.5 if self.layout.light == "dusk" else 1.0)

    def _project_cam(self, cam: np.ndarray) -> np.ndarray:
        """Pixels [..., 2] of camera-frame points [..., 3] (depth must be positive)."""
        return cam[..., :2] / cam[..., 2:3] * self._focal + self._centre

    def _mesh(self, parts: list[_Part], obj: StreetObject) -> _Mesh:
        points: list[np.ndarray] = []
        polys: list[np.ndarray] = []
        normals: list[np.ndarray] = []
        centres: list[np.ndarray] = []
        colours: list[tuple[float, float, float]] = []
        detail: list[bool] = []
        spheres = []
        shadows: list[tuple[np.ndarray, int]] = []
        sun = self.sun
        cast = self.shadow_strength > 0 and sun[2] > 0.03
        ring = np.stack([np.cos(np.linspace(0, 2 * np.pi, 14, endpoint=False)), np.sin(np.linspace(0, 2 * np.pi, 14, endpoint=False))], -1)
        to_ground = lambda q: q[..., :2] - (q[..., 2:3] / sun[2]) * sun[:2]  # noqa: E731
        foot = obj.corners_m[:4, :2]
        shadows.append((foot.mean(axis=0) + (foot - foot.mean(axis=0)) * 1.08, 90))

        def add(world: np.ndarray, colour: tuple[float, float, float], normal: np.ndarray, small: bool = False) -> None:
            detail.append(small)
            start = sum(len(q) for q in points)
            points.append(world)
            polys.append(np.arange(start, start + len(world)))
            normals.append(normal)
            centres.append(world.mean(axis=0))
            colours.append(colour)

        for part in parts:
            if part.kind == "box":
                centre = part.points.mean(axis=0)
                for face in _FACES:
                    world = part.points[list(face)]
                    normal = world.mean(axis=0) - centre
                    normal = normal / (np.linalg.norm(normal) + 1e-12)
                    add(world, _shade(part.colour, self._lambert(normal)), normal)
                if cast:
                    shadow = np.concatenate([part.points[:4, :2], to_ground(part.points[4:])])
                    shadows.append((cv2.convexHull(shadow.astype(np.float32)).reshape(-1, 2).astype(float), 255))
            elif part.kind == "quad":
                assert part.normal is not None
                add(part.points, _shade(part.colour, 0.95), part.normal, True)
            elif part.kind == "disc":
                assert part.normal is not None
                u = np.cross(part.normal, [0.0, 0.0, 1.0])
                u /= np.linalg.norm(u) + 1e-12
                world = part.points + part.radius * (ring[:, :1] * u + ring[:, 1:] * np.array([0.0, 0.0, 1.0]))
                add(world, _shade(part.colour, 0.95), part.normal, part.radius < 0.2)
            else:
                base = _shade(part.colour, self._lambert(np.array([0.0, 0.0, 1.0])) * 0.9)
                spheres.append((part.points, part.radius, base, _shade(part.colour, 1.15)))
                if cast:
                    u = np.cross(sun, [0.0, 0.0, 1.0])
                    u /= np.linalg.norm(u) + 1e-9
                    v = np.cross(sun, u)
                    circle = part.points + part.radius * (ring[:, :1] * u + ring[:, 1:] * v)
                    shadows.append((to_ground(circle), 255))
        return _Mesh(
            points=np.concatenate(points) if points else np.zeros((0, 3)),
            polys=polys,
            normals=np.array(normals).reshape(-1, 3),
            centres=np.array(centres).reshape(-1, 3),
            colours=colours,
            detail=np.array(detail, bool),
            spheres=spheres,
            shadows=shadows,
        )

    def _draw_object(self, canvas: _Canvas, frame: int, mesh: _Mesh) -> None:
        cam_pos = self.camera.position_m[frame]
        rot = self.camera.world_to_camera[frame]
        canvas.ident = _OBJECT_ID
        cam = (mesh.points - cam_pos) @ rot.T
        z = cam[:, 2]
        px = self._project_cam(np.where(z[:, None] > NEAR_M, cam, [0.0, 0.0, 1.0]))
        facing = np.einsum("mk,mk->m", mesh.normals, cam_pos - mesh.centres) > 0
        front = z > NEAR_M
        if front.all():  # the occluder silhouette for visible fractions: the hull of the object
            hull = cv2.convexHull(np.round(px * (_ID_SCALE * _SUB)).astype(np.int32))
            cv2.fillConvexPoly(canvas.ids, hull, _OBJECT_ID, cv2.LINE_8, _SHIFT)
            if float(px[:, 1].max() - px[:, 1].min()) < 24.0:
                facing &= ~mesh.detail
        for m in np.nonzero(facing)[0]:
            idx = mesh.polys[m]
            if front[idx].all():
                canvas.poly(px[idx], mesh.colours[m], ids=False)
            else:
                poly = _clip_near(cam[idx])
                if len(poly) >= 3:
                    canvas.poly(self._project_cam(poly), mesh.colours[m])
        if not mesh.spheres:
            return
        lit_cam = rot @ self.sun
        off_dir = np.array([lit_cam[0], lit_cam[1]])
        off_dir = off_dir / (np.linalg.norm(off_dir) + 1e-9)
        for centre, radius, base, light in mesh.spheres:
            c = rot @ (centre - cam_pos)
            if c[2] < radius + NEAR_M:
                continue
            centre_px = self._project_cam(c)
            r = self.camera.fx_px * radius / c[2]
            canvas.circle(centre_px, r, base)
            if self.layout.light != "overcast":
                canvas.circle(centre_px + off_dir * 0.3 * r, 0.6 * r, light)

    # -- people -----------------------------------------------------------------------------------------------

    def _draw_person(self, canvas: _Canvas, frame: int, joints: np.ndarray, height: float, look: StreetLook,
                     phone: np.ndarray | None, bag: np.ndarray | None) -> np.ndarray | None:
        """Paint one person; returns their box [4] (xyxy px) or None when not drawn."""
        cam = self.camera
        rot = cam.world_to_camera[frame]
        cam_pos = cam.position_m[frame]
        sun = self.sun
        f = cam.fx_px
        hb = height * look.build
        up = np.array([0.0, 0.0, 1.0])
        left = joints[J["l_shoulder"]] - joints[J["r_shoulder"]]
        left[2] = 0.0
        left /= np.linalg.norm(left) + 1e-9
        forward = np.cross(left, up)
        to_cam = cam_pos - joints[J["pelvis"]]
        to_cam[2] = 0.0
        to_cam /= np.linalg.norm(to_cam) + 1e-9
        facing = float(forward @ to_cam)
        overcast = self.layout.light == "overcast"
        dusk = self.layout.light == "dusk"

        def light(normal: np.ndarray) -> float:
            if overcast:
                return 0.8 + 0.15 * normal[2]
            return 0.6 + (0.25 if dusk else 0.5) * max(float(normal @ sun), 0.0)

        prims: list[tuple[float, str, tuple, tuple[float, float, float]]] = []  # (depth key, kind, args, colour)
        boxes: list[np.ndarray] = []

        def proj(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            c = (np.asarray(points) - cam_pos) @ rot.T
            return self._project_cam(c), c[..., 2]

        jpx, jz = proj(joints)
        w, h = self.size
        margin = f * 0.4 * height / max(float(jz.min()), NEAR_M)
        if (jpx[:, 0].max() + margin < 0 or jpx[:, 0].min() - margin >= w or jpx[:, 1].max() + margin < 0
                or jpx[:, 1].min() - margin >= h):
            return None

        caps: list[tuple] = []
        top_cloth, bottom_cloth, skin_cloth = _cloths(look)

        def add_capsule(a3: np.ndarray, b3: np.ndarray, ra_m: float, rb_m: float, colour, bias: float = 0.0, shade: bool = True,
                        cloth: _Cloth | None = None, u0_m: float = 0.0, folds: bool = False):
            caps.append((a3, b3, ra_m, rb_m, colour, bias, shade, cloth, u0_m, folds))

        def flush_capsules() -> None:
            """Project and shade all capsules at once: base colour from the sun against the limb axis, and a
            narrower darker capsule shifted to the side away from the sun."""
            n = len(caps)
            a3 = np.array([c[0] for c in caps])
            b3 = np.array([c[1] for c in caps])
            ra_m = np.array([c[2] for c in caps])
            rb_m = np.array([c[3] for c in caps])
            axis = b3 - a3
            axis /= np.linalg.norm(axis, axis=1, keepdims=True) + 1e-9
            perp = sun[None, :] - (axis @ sun)[:, None] * axis
            norm = np.linalg.norm(perp, axis=1)
            dark = -perp / (norm[:, None] + 1e-9)
            mid = 0.5 * (a3 + b3)
            pts, z = proj(np.concatenate([a3, b3, mid + dark * (0.5 * (ra_m + rb_m))[:, None]]))
            pa, pb, pd = pts[:n], pts[n: 2 * n], pts[2 * n:]
            za, zb = z[:n], z[n: 2 * n]
            ra, rb = f * ra_m / za, f * rb_m / zb
            toward = cam_pos[None, :] - mid
            toward /= np.linalg.norm(toward, axis=1, keepdims=True)
            facing_dark = np.maximum(np.einsum("nk,nk->n", dark, toward), 0.0)
            # Cylinder frame per capsule: toward-camera normal and the across direction, with its sign on screen.
            tw = toward - np.einsum("nk,nk->n", toward, axis)[:, None] * axis
            tw /= np.linalg.norm(tw, axis=1, keepdims=True) + 1e-9
            across = np.cross(axis, tw)
            apx, _ = proj(mid + across * 0.05)
            mpx, mz = proj(mid)
            e = apx - mpx
            dd = pb - pa
            across_sign = np.where(e[:, 1] * dd[:, 0] - e[:, 0] * dd[:, 1] >= 0, 1.0, -1.0)
            k_sun = 0.0 if overcast else (0.25 if dusk else 0.55)
            lx = k_sun * (across @ sun)
            lz = k_sun * np.einsum("nk,nk->n", tw, np.broadcast_to(sun, tw.shape)) + (0.3 if overcast else 0.08)
            amb = 0.74 if overcast else 0.68
            lengths_m = np.linalg.norm(b3 - a3, axis=1)
            if overcast:
                base = np.full(n, 0.8 + 0.15 * 0.3)
            else:
                base = (0.6 + (0.25 if dusk else 0.5) * norm) * (1.0 - 0.25 * facing_dark)
            off = pd - 0.5 * (pa + pb)
            off_len = np.hypot(off[:, 0], off[:, 1])
            lo = np.minimum(pa - ra[:, None], pb - rb[:, None]).min(axis=0)
            hi = np.maximum(pa + ra[:, None], pb + rb[:, None]).max(axis=0)
            boxes.append(np.concatenate([lo, hi]))
            for i, (_, _, _, _, colour, bias, shade, cloth, u0_m, folds) in enumerate(caps):
                key = 0.5 * float(za[i] + zb[i]) + bias
                if cloth is not None and max(ra[i], rb[i]) > 2.0:
                    prims.append((key, "tcap", (pa[i], pb[i], float(ra[i]), float(rb[i]), np.asarray(colour, np.float32), cloth,
                                                (amb, float(lx[i]), float(lz[i])), float(across_sign[i]), float(lengths_m[i]),
                                                float(0.5 * (ra_m[i] + rb_m[i])), u0_m, float(mz[i]) / f, folds), (0, 0, 0)))
                    continue
                factor = float(base[i]) if shade else 1.0
                prims.append((key, "cap", (pa[i], pb[i], float(ra[i]), float(rb[i])), _shade(colour, factor)))
                if shade and not overcast and off_len[i] > 0.4:
                    o = 0.42 * off[i]
                    prims.append((key - 1e-4, "cap_noid", (pa[i] + o, pb[i] + o, 0.6 * float(ra[i]), 0.6 * float(rb[i])),
                                  _shade(colour, factor * 0.82)))

        top, bottom, skin = look.top_bgr, look.bottom_bgr, look.skin_bgr
        sleeve = top if look.long_sleeves else skin
        for a, b, ra, rb, part in _LIMBS:
            colour = {"top": top, "bottom": bottom, "sleeve": sleeve}[part]
            cloth = {"top": top_cloth, "bottom": bottom_cloth, "sleeve": top_cloth if look.long_sleeves else skin_cloth}[part]
            bias = -0.06 if part != "bottom" else 0.04
            lower = a.endswith("knee") or a.endswith("elbow")
            u0 = float(np.linalg.norm(joints[J[a]] - joints[J[a.replace("knee", "hip").replace("elbow", "shoulder")]])) if lower else 0.0
            add_capsule(joints[J[a]], joints[J[b]], ra * hb, rb * hb, colour, bias, cloth=cloth, u0_m=u0,
                        folds=cloth is not skin_cloth)
        # Rounded shoulders (deltoids) so the arm joins the torso in a shoulder silhouette.
        for side in ("l_shoulder", "r_shoulder"):
            sh = joints[J[side]]
            elbow = joints[J[side.replace("shoulder", "elbow")]]
            add_capsule(sh + up * 0.008 * height, sh + (elbow - sh) * 0.3, 0.036 * hb, 0.031 * hb, top, -0.055, cloth=top_cloth)
        # Hands and shoes.
        for hand in ("l_hand", "r_hand"):
            add_capsule(joints[J[hand]], joints[J[hand]] - up * 0.045 * height, 0.022 * height, 0.019 * height, skin, -0.08,
                        cloth=skin_cloth)
        for ankle in ("l_ankle", "r_ankle"):
            a3 = joints[J[ankle]].copy()
            toe = a3 + forward * 0.14 * height / 1.75
            toe[2] = 0.035
            heel = a3 - forward * 0.04
            heel[2] = 0.04
            add_capsule(heel, toe, 0.042 * height / 1.75, 0.036 * height / 1.75, look.shoe_bgr, -0.02)
            sole_a, sole_b = heel.copy(), toe.copy()
            sole_a[2], sole_b[2] = 0.012, 0.01
            add_capsule(sole_a, sole_b, 0.016 * height / 1.75, 0.014 * height / 1.75, tuple(0.35 * c for c in look.shoe_bgr), -0.025,
                        shade=False)
        # Torso: a box from shoulders to hips, drawn as the hull of its projected corners, vertical gradient.
        neck, pelvis = joints[J["neck"]], joints[J["pelvis"]]
        hip_left = joints[J["l_hip"]] - joints[J["r_hip"]]
        hip_left[2] = 0
        hip_left /= np.linalg.norm(hip_left) + 1e-9
        sh_mid = 0.5 * (joints[J["l_shoulder"]] + joints[J["r_shoulder"]])
        depth_half = 0.065 * hb
        rim = [sh_mid + up * 0.045 * height + side * left * 0.06 * hb for side in (1, -1)]  # trapezius
        rim += [sh_mid + up * 0.012 * height + side * left * 0.118 * hb for side in (1, -1)]  # sloping shoulders
        waist = 0.55 * pelvis + 0.45 * sh_mid
        rim += [waist + side * left * 0.08 * hb for side in (1, -1)]
        rim += [pelvis - up * 0.02 * height + side * hip_left * 0.095 * hb for side in (1, -1)]
        torso3 = np.array([p + s * forward * depth_half for p in rim for s in (1, -1)])
        tpx, tz = proj(torso3)
        hull = cv2.convexHull(tpx.astype(np.float32)).reshape(-1, 2).astype(float)
        torso_key = float(tz.mean())
        spine = neck - pelvis
        spine_len = float(np.linalg.norm(spine))
        spine_u = spine / (spine_len + 1e-9)
        tw = to_cam - (to_cam @ spine_u) * spine_u
        tw /= np.linalg.norm(tw) + 1e-9
        t_across = np.cross(spine_u, tw)
        k_sun = 0.0 if overcast else (0.25 if dusk else 0.55)
        (sp_a, sp_b, sp_e), (sp_z, _, _) = proj(np.stack([sh_mid, pelvis, 0.5 * (sh_mid + pelvis) + t_across * 0.05]))
        mid_px = 0.5 * (sp_a + sp_b)
        prims.append((torso_key, "ttorso", (hull, sp_a, sp_b, sp_e - mid_px, f * 0.125 * hb / max(float(tz.mean()), NEAR_M),
                                            np.asarray(top, np.float32), top_cloth,
                                            (0.74 if overcast else 0.68, k_sun * float(t_across @ sun),
                                             k_sun * float(tw @ sun) + (0.3 if overcast else 0.08)),
                                            float(np.linalg.norm(sh_mid - pelvis)), 0.125 * hb, float(tz.mean()) / f), (0, 0, 0)))
        boxes.append(np.concatenate([hull.min(axis=0), hull.max(axis=0)]))
        # Coat: trapezoid from the waist to below the knees that follows the knees.
        if look.coat:
            knees = [joints[J["l_knee"]], joints[J["r_knee"]]]
            lo = [k - up * 0.04 * height for k in knees]
            spread = [lo[0] + hip_left * 0.07 * hb, lo[1] - hip_left * 0.07 * hb]
            coat3 = [waist + s * left * 0.1 * hb + t * forward * depth_half * 1.1 for s in (1, -1) for t in (1, -1)]
            coat3 += [p + t * forward * depth_half * 1.2 for p in spread for t in (1, -1)]
            cpx, _ = proj(np.array(coat3))
            chull = cv2.convexHull(cpx.astype(np.float32)).reshape(-1, 2).astype(float)
            (c_a, c_b, c_e), _ = proj(np.stack([waist, 0.5 * (lo[0] + lo[1]), waist + t_across * 0.05]))
            prims.append((torso_key - 0.03, "ttorso", (chull, c_a, c_b, c_e - c_a, f * 0.16 * hb / max(float(tz.mean()), NEAR_M),
                                                       np.asarray(top, np.float32) * 0.92, top_cloth,
                                                       (0.74 if overcast else 0.68, k_sun * float(t_across @ sun),
                                                        k_sun * float(tw @ sun) + (0.3 if overcast else 0.08)),
                                                       float(np.linalg.norm(waist - lo[0])), 0.16 * hb, float(tz.mean()) / f), (0, 0, 0)))
            boxes.append(np.concatenate([chull.min(axis=0), chull.max(axis=0)]))
        # Backpack.
        if look.backpack:
            centre = 0.6 * sh_mid + 0.4 * pelvis - forward * (depth_half + 0.09)
            pack3 = np.array([centre + sx * left * 0.13 + sz * up * 0.2 + sy * forward * 0.09 for sx in (1, -1) for sz in (1, -1) for sy in (1, -1)])
            ppx, pz = proj(pack3)
            phull = cv2.convexHull(ppx.astype(np.float32)).reshape(-1, 2).astype(float)
            prims.append((float(pz.mean()), "poly", (phull,), _shade(look.bag_bgr, light(-forward if facing > 0 else forward))))
        # Neck, head, hair, face, hat.
        head = joints[J["head"]]
        add_capsule(neck - up * 0.02 * height, head - up * 0.04 * height, 0.03 * height, 0.028 * height, skin, -0.01)
        (hc,), (hz,) = proj(head[None])
        ry, rx = f * 0.066 * height / hz, f * 0.05 * height / hz
        fwd_px = proj((head + forward * 0.05)[None])[0][0] - hc
        fwd_px = fwd_px / (np.hypot(*fwd_px) + 1e-9)
        head_key = hz - 0.05
        # Hair with volume: a crown above and behind the face, longer at the back when seen from behind.
        back_px = -fwd_px * rx * 0.12
        prims.append((head_key + 2e-3, "ell", (hc + back_px - np.array([0, 0.1 * ry]), (rx * 1.07, ry * 1.06), 0.0),
                      _shade(look.hair_bgr, 0.8)))
        prims.append((head_key, "ell", (hc - np.array([0, 0.2 * ry]) + back_px * 0.5, (rx * 1.02, ry * 0.85), 0.0),
                      _shade(look.hair_bgr, 1.05)))
        if facing < 0.2:
            prims.append((head_key + 1e-3, "ell", (hc + back_px + np.array([0, 0.25 * ry]), (rx * 0.95, ry * 0.8), 0.0),
                          _shade(look.hair_bgr, 0.9)))
        # Shadow under the chin on the neck.
        prims.append((head_key + 3e-3, "ell", (hc + np.array([0, 0.95 * ry]), (rx * 0.5, ry * 0.22), 0.0), _shade(skin, 0.6)))
        if facing > -0.35:
            side_off = fwd_px * rx * 0.35 * (1.0 - max(facing, 0.0))
            face_c = hc + side_off + np.array([0.0, 0.14 * ry])
            face_axes = (rx * (0.62 + 0.3 * max(facing, 0.0)), ry * 0.8)
            face_l = light(forward) if not overcast else 0.9
            prims.append((head_key - 1e-3, "ell", (face_c, face_axes, 0.0), _shade(skin, face_l * 0.85)))
            lit_px = proj((head + sun * 0.05)[None])[0][0] - hc
            lit_px = lit_px / (np.hypot(*lit_px) + 1e-9) * (0.0 if overcast else 0.18)
            prims.append((head_key - 1.5e-3, "ell", (face_c + lit_px * np.array(face_axes) - np.array([0, 0.05 * ry]),
                                                     (face_axes[0] * 0.8, face_axes[1] * 0.82), 0.0), _shade(skin, face_l * 1.02)))
            if ry >= 6.0 and facing > 0.1:  # eyes, brows, nose shade and mouth
                ex = face_axes[0] * 0.42
                eye_r = max(0.09 * rx, 0.6)
                centre = face_c + side_off * 0.4
                for sx in (-1.0, 1.0):
                    e_c = centre + np.array([sx * ex, -0.12 * ry])
                    prims.append((head_key - 2.5e-3, "ell", (e_c, (eye_r * 1.5, eye_r), 0.0), (235.0, 235.0, 235.0)))
                    prims.append((head_key - 2.6e-3, "ell", (e_c, (eye_r, eye_r), 0.0), (35.0, 30.0, 30.0)))
                    prims.append((head_key - 2.6e-3, "line", (e_c + np.array([-eye_r * 1.8, -eye_r * 2.4]), e_c + np.array([eye_r * 1.8, -eye_r * 2.6]),
                                                              max(eye_r * 0.7, 1.0)), _shade(look.hair_bgr, 0.8)))
                prims.append((head_key - 2.5e-3, "ell", (centre + np.array([0.15 * rx * np.sign(side_off[0] + 1e-9), 0.12 * ry]),
                                                         (eye_r * 0.9, eye_r * 2.2), 0.0), _shade(skin, face_l * 0.65)))
                prims.append((head_key - 2.5e-3, "ell", (centre + np.array([0.0, 0.42 * ry]), (face_axes[0] * 0.32, max(eye_r * 0.6, 0.6)), 0.0),
                              (float(skin[0]) * 0.45, float(skin[1]) * 0.45, min(float(skin[2]) * 0.7 + 20, 255.0))))
        if look.hat:
            prims.append((head_key - 2e-3, "ell", (hc - np.array([0, 0.55 * ry]), (rx * 1.35, ry * 0.22), 0.0), _shade(look.hat_bgr, 0.85)))
            prims.append((head_key - 3e-3, "ell", (hc - np.array([0, 0.68 * ry]), (rx * 0.98, ry * 0.5), 0.0), _shade(look.hat_bgr, 1.0)))
        boxes.append(np.array([hc[0] - 1.35 * rx, hc[1] - 1.1 * ry, hc[0] + 1.35 * rx, hc[1] + ry]))
        # Shoulder bag with its strap from the far-side shoulder (cross-body).
        if bag is not None:
            bag = np.asarray(bag, float)
            bag_left = float((bag - pelvis) @ left)
            strap_from = joints[J["r_shoulder"]] if bag_left > 0 else joints[J["l_shoulder"]]
            bag3 = np.array([bag + sx * left * 0.05 + sy * forward * 0.15 + sz * up * 0.12 for sx in (1, -1) for sy in (1, -1) for sz in (1, -1)])
            bpx, bz = proj(bag3)
            bhull = cv2.convexHull(bpx.astype(np.float32)).reshape(-1, 2).astype(float)
            (s_px, b_px), (sz_, _) = proj(np.stack([strap_from + up * 0.02, bag + up * 0.12]))
            strap_key = min(torso_key - 0.05, float(bz.mean()) - 0.01) if facing > 0 else float(bz.mean())
            prims.append((float(bz.mean()) - 0.02, "poly", (bhull,), _shade(look.bag_bgr, 0.9)))
            rr = max(f * 0.012 / max(sz_, 0.3), 0.6)
            prims.append((strap_key, "cap", (s_px, b_px, rr, rr), _shade(look.bag_bgr, 0.7)))
            boxes.append(np.concatenate([bhull.min(axis=0), bhull.max(axis=0)]))
        # Phone: a dark slab at the hand.
        if phone is not None:
            phone = np.asarray(phone, float)
            ph3 = np.array([phone + sx * left * 0.037 + sz * up * 0.075 + sy * forward * 0.005 for sx in (1, -1) for sz in (1, -1) for sy in (1, -1)])
            fpx, fz = proj(ph3)
            fhull = cv2.convexHull(fpx.astype(np.float32)).reshape(-1, 2).astype(float)
            prims.append((float(fz.min()) - 0.1, "poly", (fhull,), (28.0, 24.0, 22.0)))
        del jpx, jz
        flush_capsules()
        allb = np.array(boxes)
        box = np.concatenate([allb[:, :2].min(axis=0), allb[:, 2:].max(axis=0)])
        if box[2] < 0 or box[0] >= w or box[3] < 0 or box[1] >= h:
            return None
        for _, kind, args, colour in sorted(prims, key=lambda p: -p[0]):
            if kind == "cap":
                canvas.capsule(args[0], args[1], args[2], args[3], colour)
            elif kind == "cap_noid":
                canvas.capsule(args[0], args[1], args[2], args[3], colour, ids=False)
            elif kind == "grad":
                canvas.gradient_poly(*args)
            elif kind == "tcap":
                _paint_capsule(canvas, *args)
            elif kind == "ttorso":
                _paint_torso(canvas, *args)
            elif kind == "line":
                cv2.line(canvas.image, tuple(int(round(v * _SUB)) for v in args[0]), tuple(int(round(v * _SUB)) for v in args[1]),
                         colour, max(int(round(args[2])), 1), cv2.LINE_AA, _SHIFT)
            elif kind == "poly":
                canvas.poly(args[0], colour)
            else:
                canvas.ellipse(args[0], args[1], args[2], colour)
        return box

    # -- frame ------------------------------------------------------------------------------------------------

    def render(self, frame: int, joints_m: list[np.ndarray], heights_m: list[float], looks: list[StreetLook],
               phones_m: list[np.ndarray | None], bags_m: list[np.ndarray | None]) -> RenderedFrame:
        """Frame ``frame`` with P people.

        Args:
            frame: frame index into the camera's per-frame pose.
            joints_m: P arrays [15, 3] world joints (metres, order ``training.sim.skeleton.JOINTS``) at this frame.
            heights_m: P body heights, metres.
            looks: P looks.
            phones_m: P phone positions [3] (world metres) while in the hand, else None.
            bags_m: P shoulder-bag positions [3] (world metres) for people carrying one, else None.
        """
        w, h = self.size
        cam = self.camera
        people = len(joints_m)
        image = np.empty((h, w, 3), np.uint8)
        h_left, h_right, h_mid = self._horizon_rows(frame)
        self._draw_sky(image, h_mid)
        first = int(np.clip(np.ceil(max(h_left, h_right)) + 1, 0, h))
        self._draw_ground(image, frame, first)
        depth = np.array([float(cam.to_camera(frame, j[J["pelvis"]])[2]) for j in joints_m]) if people else np.zeros(0)
        min_depth = np.array([float(cam.to_camera(frame, j)[:, 2].min()) for j in joints_m]) if people else np.zeros(0)
        drawable = [p for p in range(people) if min_depth[p] > NEAR_M + 0.1]
        self._draw_shadows(image, frame, [(p, np.asarray(joints_m[p], float), float(heights_m[p])) for p in drawable])
        self._draw_facades(image, frame)
        canvas = _Canvas(image)
        # Painter's list: objects keyed by their nearest corner depth, people by pelvis depth.
        items: list[tuple[float, str, int]] = []
        if len(self.object_corners):
            oc = cam.to_camera(frame, self.object_corners)
            px = self._project_cam(np.where(oc[..., 2:3] > NEAR_M, oc, np.nan))
            for k in range(len(oc)):
                z = oc[k, :, 2]
                if z.max() <= NEAR_M:
                    continue
                ok = z > NEAR_M
                if ok.all():
                    xs, ys = px[k, :, 0], px[k, :, 1]
                    if xs.max() < 0 or xs.min() >= w or ys.max() < 0 or ys.min() >= h:
                        continue
                items.append((float(max(z.min(), 0.0)), "obj", k))
        items += [(float(depth[p]), "person", p) for p in drawable]
        boxes = np.full((people, 4), np.nan)
        own_counts = np.zeros(people)
        for _, kind, index in sorted(items, key=lambda it: -it[0]):
            if kind == "obj":
                self._draw_object(canvas, frame, self.object_meshes[index])
                continue
            canvas.ident = index + 1
            box = self._draw_person(canvas, frame, np.asarray(joints_m[index], float), float(heights_m[index]), looks[index],
                                    phones_m[index], bags_m[index])
            if box is not None:
                boxes[index] = box
                # Everything this person just painted carries their id: their own (in-frame) pixel count.
                hs, ws = canvas.ids.shape
                x0, y0 = max(int(box[0] * _ID_SCALE) - 1, 0), max(int(box[1] * _ID_SCALE) - 1, 0)
                x1, y1 = min(int(box[2] * _ID_SCALE) + 2, ws), min(int(box[3] * _ID_SCALE) + 2, hs)
                if x1 > x0 and y1 > y0:
                    own_counts[index] = float(np.count_nonzero(canvas.ids[y0:y1, x0:x1] == index + 1))
        visible = np.zeros(people)
        if people:
            counts = np.bincount(canvas.ids.ravel(), minlength=256)
            for p in range(people):
                if np.isfinite(boxes[p, 0]) and own_counts[p] > 0:
                    visible[p] = min(counts[p + 1] / own_counts[p], 1.0)
        shoulders = np.zeros((people, 2, 2))
        for p in range(people):
            shoulders[p], _ = cam.project(frame, np.asarray(joints_m[p])[[J["l_shoulder"], J["r_shoulder"]]])
        image = self._camera_effects(image, frame)
        return RenderedFrame(image=image, box_xyxy_px=boxes, depth_m=depth, shoulders_px=shoulders, visible_fraction=visible)

    def _camera_effects(self, image: np.ndarray, frame: int) -> np.ndarray:
        """Zoom motion blur, gain/tint/vignette, sensor noise, JPEG round trip."""
        cam = self.camera
        w, h = self.size
        speed = float(cam.speed_mps[frame])
        if speed > 0.2:
            # Zoom blur about the focus of expansion: the scene grows by ~speed·exposure/depth during the exposure.
            # Two half-steps of "average with a slightly enlarged copy" give a 4-tap binomial smear, not a ghost.
            zoom = min(speed * self.exposure_s / 7.0, 0.025)
            ahead = cam.to_camera(frame, cam.position_m[frame] + np.array([0.0, 100.0, 0.0]))
            foe = self._project_cam(ahead) if ahead[2] > 1 else np.array([w / 2, h / 2])
            # Done at half resolution and blended back by a weight that grows with the smear (soft, cheap).
            scale = np.sqrt(1.0 + zoom)
            half = cv2.resize(image, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
            m = np.array([[scale, 0.0, (1 - scale) * foe[0] / 2], [0.0, scale, (1 - scale) * foe[1] / 2]])
            for _ in range(2):
                smeared = cv2.warpAffine(half, m, (w // 2, h // 2), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
                half = cv2.addWeighted(half, 0.5, smeared, 0.5, 0.0)
            weight = 0.75 * min(zoom / 0.012, 1.0)
            image = cv2.addWeighted(image, 1.0 - weight, cv2.resize(half, (w, h), interpolation=cv2.INTER_LINEAR), weight, 0.0)
        gain = float(self.gain[min(frame, len(self.gain) - 1)]) * self.vmap_peak
        image = cv2.multiply(image, self.vmap, scale=gain / 255.0)
        ox, oy = int(self.rng.integers(32)), int(self.rng.integers(32))
        image = cv2.addWeighted(image, 1.0, self.noise_bank[oy: oy + h, ox: ox + w], 1.0, -128.0)
        ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        return cv2.imdecode(data, cv2.IMREAD_COLOR) if ok else image


def _timing_printout(frames: int = 60) -> None:
    """Print the median render time per 1280x720 frame with 5 people in view, on one OpenCV thread."""
    import dataclasses
    import time

    from training.sim.skeleton import JOINTS
    from training.sim.street.camera import random_street_camera

    cv2.setNumThreads(1)
    rng = np.random.default_rng(7)
    camera = random_street_camera(rng, frames / 30.0, 30.0)
    fx = 640.0 / np.tan(np.radians(70.0) / 2.0)
    camera = dataclasses.replace(camera, width_px=1280, height_px=720, hfov_rad=float(np.radians(70.0)), fx_px=fx, fy_px=fx,
                                 cx_px=640.0, cy_px=360.0)
    layout = random_layout(rng, camera)
    renderer = StreetRenderer(rng, camera, layout, len(camera.speed_mps), 30.0)

    def standing(x: float, y: float, height: float) -> np.ndarray:
        up = np.array([0.0, 0.0, 1.0])
        points = {"pelvis": 0.53, "neck": 0.84, "head": 0.94}
        joints = {k: np.array([x, y, 0.0]) + up * v * height for k, v in points.items()}
        for side, sign in (("l", -1.0), ("r", 1.0)):
            lateral = np.array([sign, 0.0, 0.0])
            joints[f"{side}_shoulder"] = joints["neck"] + lateral * 0.115 * height - up * 0.02
            joints[f"{side}_elbow"] = joints[f"{side}_shoulder"] - up * 0.186 * height
            joints[f"{side}_hand"] = joints[f"{side}_elbow"] - up * 0.24 * height
            joints[f"{side}_hip"] = joints["pelvis"] + lateral * 0.06 * height
            joints[f"{side}_knee"] = joints[f"{side}_hip"] - up * 0.245 * height
            joints[f"{side}_ankle"] = joints[f"{side}_knee"] - up * 0.25 * height
        return np.array([joints[name] for name in JOINTS])

    times = []
    for frame in range(len(camera.speed_mps)):
        y = float(camera.position_m[frame, 1])
        people = [standing(x, y + d, 1.7) for x, d in ((-2.0, 6.0), (0.5, 9.0), (2.0, 12.0), (-1.0, 15.0), (1.2, 20.0))]
        looks = [random_look(np.random.default_rng(k)) for k in range(5)]
        start, cpu = time.perf_counter(), time.process_time()
        out = renderer.render(frame, people, [1.7] * 5, looks, [None] * 5, [None] * 5)
        times.append((time.perf_counter() - start, time.process_time() - cpu))
    wall, cpu_s = np.array(times).T
    print(f"street render 1280x720, 5 people ({int(np.isfinite(out.box_xyxy_px[:, 0]).sum())} in view), light {layout.light}, "
          f"{len(layout.objects)} objects, moving {int((camera.speed_mps > 0.2).sum())}/{len(wall)} frames: median "
          f"{1000 * np.median(wall):.1f} ms/frame wall (min {1000 * wall.min():.1f}), {1000 * np.median(cpu_s):.1f} ms CPU")


if __name__ == "__main__":
    _timing_printout()
