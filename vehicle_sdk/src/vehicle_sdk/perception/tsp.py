"""Temporal superpixels per track, in the spirit of Chang, Wei and Fisher (CVPR 2013).

Each track owns a fixed-size crop grid laid over its box (``crop_px``, e.g. 40x80), so a superpixel's place
is box-relative and survives the box moving and scaling. Per frame:

1. the mean optical flow (dx, dy) of every live superpixel over its pixels of the previous frame is
   reported: the superpixel's motion from the previous frame to this one, in image px/frame;
2. labels are carried forward by that flow (each pixel splatted to where the flow takes it, in the new
   box's grid), and each superpixel's predicted centroid is where its pixels landed;
3. a few SLIC iterations on the new crop's CIELAB colours, with every superpixel pulled toward its
   predicted position and previous colour (the temporal prior that keeps identities alive);
4. topology: each superpixel keeps only its largest connected piece, orphans join a neighbour;
5. deaths: superpixels shrunk below ``min_area_fraction`` of the target area die (slid out of the box,
   or squeezed by neighbours) and go to a graveyard; births: superpixels grown past
   ``split_area_fraction`` split in two along their principal axis; a newborn takes the identity of a
   recently dead superpixel with a close position and colour (re-identification, Chang's "switch" move).

Deviations from the original, for speed: no Gaussian-process colour model, no explicit simple-point test
(connectivity is restored after each step instead), and splits/merges are greedy area rules, not
posterior-scored moves.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from vehicle_sdk.perception import tsp_kernels
from vehicle_sdk.perception.types import Detections


@dataclass(frozen=True)
class TspOptions:
    """Settings of the temporal superpixels.

    Attributes:
        crop_px: (width, height) of the per-track grid laid over the box.
        superpixels: K, target number of superpixels per person.
        compactness: SLIC's m: larger is more regular, less colour-driven.
        iterations: SLIC iterations per frame (``initial_iterations`` at a track's first frame).
        prior_weight: weight of the predicted position/previous colour, in pixels' worth.
        min_area_fraction: a superpixel under this fraction of the target area dies.
        split_area_fraction: a superpixel over this multiple of the target area splits.
        reid_frames: how long a dead superpixel can be re-identified.
        reid_colour: largest CIELAB distance for re-identification.
        max_unseen_frames: a track's state is dropped after this many frames without it.
    """

    crop_px: tuple[int, int] = (40, 80)
    superpixels: int = 16
    compactness: float = 30.0
    iterations: int = 2
    initial_iterations: int = 6
    prior_weight: float = 40.0
    min_area_fraction: float = 0.1
    split_area_fraction: float = 3.0
    reid_frames: int = 30
    reid_colour: float = 25.0
    max_unseen_frames: int = 30


@dataclass
class _Dead:
    identity: int
    xy: np.ndarray
    lab: np.ndarray
    frame: int


@dataclass
class _TrackState:
    labels: np.ndarray
    xyxy_px: np.ndarray
    identity: list[int]
    centroid_xy: np.ndarray
    centroid_lab: np.ndarray
    frame: int
    next_identity: int
    graveyard: list[_Dead] = field(default_factory=list)


@dataclass(frozen=True)
class SuperpixelFrame:
    """One frame's superpixel output, flat over all tracks (M rows).

    Attributes:
        track_id: int64 [M].
        superpixel_id: int64 [M], identity within its track.
        flow_px: float32 [M, 2], mean flow (dx, dy) from the previous frame to this one, px/frame.
        labels: per track id, int32 [crop_h, crop_w] superpixel identities on the track's grid this frame
            (for drawing and for lifetime studies).
    """

    track_id: np.ndarray
    superpixel_id: np.ndarray
    flow_px: np.ndarray
    labels: dict[int, np.ndarray]


def _crop(image: np.ndarray, xyxy: np.ndarray, size: tuple[int, int], interpolation: int) -> np.ndarray:
    """``image`` sampled on a ``size`` grid over box ``xyxy`` (border replicated outside the frame)."""
    width, height = size
    x0, y0, x1, y1 = (float(v) for v in xyxy)
    scale_x, scale_y = (x1 - x0) / width, (y1 - y0) / height
    # Pixel centres of the grid, mapped into the image.
    warp = np.float32([[scale_x, 0, x0 + 0.5 * scale_x - 0.5], [0, scale_y, y0 + 0.5 * scale_y - 0.5]])
    return cv2.warpAffine(image, warp, size, flags=interpolation | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE)


class TemporalSuperpixels:
    """Temporal superpixels for every track of one video: call :meth:`update` once per frame, in order."""

    def __init__(self, options: TspOptions | None = None) -> None:
        self.options = options or TspOptions()
        width, height = self.options.crop_px
        self._area = width * height / self.options.superpixels
        self._spacing = float(np.sqrt(self._area))
        self._states: dict[int, _TrackState] = {}
        self._grid_y, self._grid_x = np.mgrid[0:height, 0:width].astype(np.float32)

    def reset(self) -> None:
        self._states.clear()

    def update(self, frame_index: int, image_bgr: np.ndarray, tracks: Detections, flow: np.ndarray | None) -> SuperpixelFrame:
        """Advance every track to ``frame_index``.

        Args:
            frame_index: 0-based index of this frame; frames must come in increasing order.
            image_bgr: uint8 [H, W, 3], this frame.
            tracks: tracked boxes in this frame's pixels (``track_id`` ≥ 0).
            flow: float32 [H, W, 2], flow from the previous frame to this one at the previous frame's pixels,
                or None at the first frame (no motion reported then).
        """
        out_track, out_id, out_flow = [], [], []
        labels_out: dict[int, np.ndarray] = {}
        for xyxy, track in zip(tracks.xyxy_px, tracks.track_id):
            track = int(track)
            crop = cv2.GaussianBlur(_crop(image_bgr, xyxy, self.options.crop_px, cv2.INTER_AREA), (3, 3), 0)
            lab = cv2.cvtColor(crop, cv2.COLOR_BGR2LAB).astype(np.float32)
            state = self._states.get(track)
            if state is None or frame_index - state.frame > self.options.max_unseen_frames:
                state = self._start(lab, xyxy, frame_index)
            else:
                consecutive = flow is not None and state.frame == frame_index - 1
                if consecutive:
                    motion = self._mean_flow(state, flow)
                    live = np.flatnonzero(np.bincount(state.labels.ravel(), minlength=len(state.identity)) > 0)
                    out_track.extend([track] * len(live))
                    out_id.extend(state.identity[k] for k in live)
                    out_flow.extend(motion[live])
                    self._advance(state, lab, xyxy, frame_index, flow)
                else:
                    self._advance(state, lab, xyxy, frame_index, None)
                if not state.identity:
                    # Every superpixel slid off the grid (a box that jumped, often an identity swap
                    # between tiny boxes): seed afresh with new identities, keeping the dead for
                    # re-identification.
                    state = self._start(lab, xyxy, frame_index, state)
            self._states[track] = state
            labels_out[track] = np.asarray(state.identity, np.int32)[state.labels]
        for track in [t for t, s in self._states.items() if frame_index - s.frame > self.options.max_unseen_frames]:
            del self._states[track]
        return SuperpixelFrame(
            np.asarray(out_track, np.int64),
            np.asarray(out_id, np.int64),
            np.asarray(out_flow, np.float32).reshape(-1, 2),
            labels_out,
        )

    def _start(self, lab: np.ndarray, xyxy: np.ndarray, frame_index: int, previous: _TrackState | None = None) -> _TrackState:
        """Seed a track's superpixels on a regular grid; after ``previous`` they get fresh identities."""
        width, height = self.options.crop_px
        columns = max(1, int(round(np.sqrt(self.options.superpixels * width / height))))
        rows = max(1, int(np.ceil(self.options.superpixels / columns)))
        xs = (np.arange(columns) + 0.5) * width / columns
        ys = (np.arange(rows) + 0.5) * height / rows
        centroid_xy = np.array([(x, y) for y in ys for x in xs], np.float32)
        seeds = np.clip(centroid_xy.astype(int), 0, [width - 1, height - 1])
        centroid_lab = lab[seeds[:, 1], seeds[:, 0]].copy()
        first = previous.next_identity if previous is not None else 0
        state = _TrackState(
            labels=np.full((height, width), -1, np.int32),
            xyxy_px=np.asarray(xyxy, np.float32).copy(),
            identity=list(range(first, first + len(centroid_xy))),
            centroid_xy=centroid_xy,
            centroid_lab=centroid_lab,
            frame=frame_index,
            next_identity=first + len(centroid_xy),
            graveyard=list(previous.graveyard) if previous is not None else [],
        )
        self._refine(state, lab, self.options.initial_iterations, None, None)
        return state

    def _mean_flow(self, state: _TrackState, flow: np.ndarray) -> np.ndarray:
        """[K, 2] mean flow of each slot over its pixels in the previous frame's crop."""
        crop_flow = _crop(flow, state.xyxy_px, self.options.crop_px, cv2.INTER_LINEAR)
        labels = state.labels.ravel()
        count = np.maximum(np.bincount(labels, minlength=len(state.identity)), 1)
        return np.stack(
            [np.bincount(labels, crop_flow[..., c].ravel(), minlength=len(state.identity)) / count for c in (0, 1)],
            axis=1,
        ).astype(np.float32)

    def _advance(self, state: _TrackState, lab: np.ndarray, xyxy: np.ndarray, frame_index: int, flow: np.ndarray | None) -> None:
        width, height = self.options.crop_px
        old = state.xyxy_px
        new = np.asarray(xyxy, np.float32)
        # Image position of each old grid pixel, moved by the flow, then expressed on the new box's grid.
        image_x = old[0] + (self._grid_x + 0.5) * (old[2] - old[0]) / width
        image_y = old[1] + (self._grid_y + 0.5) * (old[3] - old[1]) / height
        if flow is not None:
            crop_flow = _crop(flow, old, self.options.crop_px, cv2.INTER_LINEAR)
            image_x = image_x + crop_flow[..., 0]
            image_y = image_y + crop_flow[..., 1]
        target_x = ((image_x - new[0]) * width / max(new[2] - new[0], 1e-3) - 0.5).astype(np.float32)
        target_y = ((image_y - new[1]) * height / max(new[3] - new[1], 1e-3) - 0.5).astype(np.float32)
        count = len(state.identity)
        labels = state.labels.ravel()
        pixels = np.maximum(np.bincount(labels, minlength=count), 1)
        predicted = np.stack(
            [np.bincount(labels, target_x.ravel(), minlength=count), np.bincount(labels, target_y.ravel(), minlength=count)],
            axis=1,
        ) / pixels[:, None]
        splatted = np.full((height, width), -1, np.int32)
        tsp_kernels.splat(state.labels, target_x, target_y, splatted)
        state.labels = splatted
        state.xyxy_px = new.copy()
        state.frame = frame_index
        state.centroid_xy = predicted.astype(np.float32)
        self._refine(state, lab, self.options.iterations, predicted.astype(np.float32), state.centroid_lab.copy())

    def _refine(
        self, state: _TrackState, lab: np.ndarray, iterations: int, prior_xy: np.ndarray | None, prior_lab: np.ndarray | None
    ) -> None:
        options = self.options
        for _ in range(iterations):
            present = np.bincount(state.labels[state.labels >= 0], minlength=len(state.identity)) > 0
            alive = present | (prior_xy is None)
            if not alive.any():
                alive[:] = True
            tsp_kernels.assign(lab, state.centroid_xy, state.centroid_lab, alive, self._spacing, options.compactness, state.labels)
            self._update_centroids(state, lab, prior_xy, prior_lab)
        tsp_kernels.keep_largest_components(state.labels, len(state.identity))
        tsp_kernels.fill_holes(state.labels)
        self._births_and_deaths(state, lab)
        self._update_centroids(state, lab, None, None)

    def _update_centroids(self, state: _TrackState, lab: np.ndarray, prior_xy: np.ndarray | None, prior_lab: np.ndarray | None) -> None:
        count = len(state.identity)
        labels = state.labels.ravel()
        valid = labels >= 0
        labels = labels[valid]
        pixels = np.bincount(labels, minlength=count).astype(np.float32)
        weight = self.options.prior_weight if prior_xy is not None else 0.0
        sums_xy = np.stack(
            [np.bincount(labels, self._grid_x.ravel()[valid], minlength=count), np.bincount(labels, self._grid_y.ravel()[valid], minlength=count)],
            axis=1,
        )
        flat_lab = lab.reshape(-1, 3)[valid]
        sums_lab = np.stack([np.bincount(labels, flat_lab[:, c], minlength=count) for c in range(3)], axis=1)
        has = pixels > 0
        denominator = (pixels + weight)[:, None]
        if prior_xy is not None and prior_lab is not None:
            state.centroid_xy = np.where(has[:, None], (sums_xy + weight * prior_xy) / denominator, state.centroid_xy).astype(np.float32)
            state.centroid_lab = np.where(has[:, None], (sums_lab + weight * prior_lab) / denominator, state.centroid_lab).astype(np.float32)
        else:
            safe = np.maximum(pixels, 1)[:, None]
            state.centroid_xy = np.where(has[:, None], sums_xy / safe, state.centroid_xy).astype(np.float32)
            state.centroid_lab = np.where(has[:, None], sums_lab / safe, state.centroid_lab).astype(np.float32)

    def _births_and_deaths(self, state: _TrackState, lab: np.ndarray) -> None:
        options = self.options
        pixels = np.bincount(state.labels[state.labels >= 0], minlength=len(state.identity))
        # Deaths: every slot that lost all or most of its pixels; its pixels go to neighbours.
        width, height = options.crop_px
        for slot in np.flatnonzero(pixels < options.min_area_fraction * self._area):
            # Remembered where it left the grid: one that slid out of the box comes back at the edge.
            last_xy = np.clip(state.centroid_xy[slot], 0, [width - 1, height - 1]).astype(np.float32)
            state.graveyard.append(_Dead(state.identity[slot], last_xy, state.centroid_lab[slot].copy(), state.frame))
            state.identity[slot] = -1
            state.labels[state.labels == slot] = -1
        tsp_kernels.fill_holes(state.labels)
        state.graveyard = [d for d in state.graveyard if state.frame - d.frame <= options.reid_frames]
        # Births: split oversized superpixels along their principal axis; the half away from the old
        # centre is the newborn.
        pixels = np.bincount(state.labels[state.labels >= 0], minlength=len(state.identity))
        for slot in np.flatnonzero(pixels > options.split_area_fraction * self._area):
            ys, xs = np.nonzero(state.labels == slot)
            points = np.stack([xs, ys], axis=1).astype(np.float32)
            centre = points.mean(axis=0)
            _, vectors = np.linalg.eigh(np.cov((points - centre).T))
            side = (points - centre) @ vectors[:, -1] > 0
            born_xy = points[side].mean(axis=0)
            born_lab = lab[ys[side], xs[side]].mean(axis=0)
            identity = self._reidentify(state, born_xy, born_lab)
            state.labels[ys[side], xs[side]] = self._new_slot(state, identity, born_xy, born_lab)
        self._compact(state)

    def _reidentify(self, state: _TrackState, xy: np.ndarray, lab: np.ndarray) -> int:
        best, best_distance = None, np.inf
        for dead in state.graveyard:
            if np.linalg.norm(dead.xy - xy) > 1.5 * self._spacing:
                continue
            distance = float(np.linalg.norm(dead.lab - lab))
            if distance < self.options.reid_colour and distance < best_distance:
                best, best_distance = dead, distance
        if best is None:
            state.next_identity += 1
            return state.next_identity - 1
        state.graveyard.remove(best)
        return best.identity

    @staticmethod
    def _new_slot(state: _TrackState, identity: int, xy: np.ndarray, lab: np.ndarray) -> int:
        state.identity.append(identity)
        state.centroid_xy = np.vstack([state.centroid_xy, xy[None]]).astype(np.float32)
        state.centroid_lab = np.vstack([state.centroid_lab, lab[None]]).astype(np.float32)
        return len(state.identity) - 1

    @staticmethod
    def _compact(state: _TrackState) -> None:
        """Drop dead slots so the kernels see only live superpixels."""
        keep = np.array([i >= 0 for i in state.identity], bool)
        if keep.all():
            return
        remap = np.cumsum(keep) - 1
        state.labels = np.where(state.labels >= 0, remap[np.maximum(state.labels, 0)], -1).astype(np.int32)
        state.identity = [i for i in state.identity if i >= 0]
        state.centroid_xy = state.centroid_xy[keep]
        state.centroid_lab = state.centroid_lab[keep]
