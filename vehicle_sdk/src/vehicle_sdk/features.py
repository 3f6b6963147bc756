"""Per-window visual features (docs/contracts.md, "Per-window features"): the one implementation training and the vehicle share.

The front end writes what it sees, frame by frame, into a :class:`PerceptionLog` (tracked boxes with
shoulders, and the mean flow of each temporal superpixel). :func:`window_features` cuts one window out of
it, per track:

- ``v``: float32 [K_n, T, 2], mean optical flow (dx, dy) in px/frame of each of the track's K_n superpixels;
- ``b``: float32 [T, 2], box (height, width) in px;
- ``k``: float32 [T, 4], (left x, left y, right x, right y) shoulder offsets from the box centre in px;

with the contract's rules: a gap of at most ``max_gap_frames`` between two sightings (a short occlusion) is
linearly interpolated; every other frame without a sighting (out of view, or a long gap) is zero. The same
rule holds per shoulder and per superpixel. Pixels are those of the log's frame size (691x389 by default).
Nothing is normalised here: normalisation constants travel in the model card.

:func:`write_feature_cache` / :func:`read_feature_cache` store a log and all its windows in one ``.npz``.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from vehicle_sdk.boxes import pairwise_iou
from vehicle_sdk.window import WindowSpec

CACHE_FORMAT = "rendezvous-features/1"


_SPEC = WindowSpec()


@dataclass(frozen=True)
class FeatureOptions:
    """How windows are cut (window and stride default to :class:`~vehicle_sdk.window.WindowSpec`'s).

    Attributes:
        window_frames: T, frames per window.
        stride_frames: frames between window starts.
        max_gap_frames: longest run of missing frames that counts as a short occlusion and is interpolated.
        min_track_frames: sightings a track needs inside the window to be a candidate (1 here, so a feature
            cache keeps every track; matching and training apply the card's ``WindowSpec.min_track_frames``).
        min_superpixel_fraction: a superpixel is kept when it was seen in at least this fraction of the
            frames its track was seen in the window (short-lived superpixels would be mostly zeros).
    """

    window_frames: int = _SPEC.frames
    stride_frames: int = _SPEC.stride_frames
    max_gap_frames: int = 15
    min_track_frames: int = 1
    min_superpixel_fraction: float = 0.5

    @classmethod
    def for_window(cls, spec: WindowSpec) -> FeatureOptions:
        """The options that cut ``spec``'s windows and keep its candidates."""
        return cls(window_frames=spec.frames, stride_frames=spec.stride_frames, min_track_frames=spec.min_track_frames)


@dataclass
class PerceptionLog:
    """What the front end saw, frame by frame, as flat parallel arrays (one row per track per frame).

    Attributes:
        frame_utc_ns: int64 [F], UTC ns of frames 0..F-1.
        size_px: (width, height) of the frames the pixels refer to.
        track_frame: int64 [R], 0-based frame of each track row.
        track_id: int64 [R].
        track_xyxy_px: float32 [R, 4], box (x_min, y_min, x_max, y_max) in px.
        track_shoulders_px: float32 [R, 2, 3], (left, right) × (x_px, y_px, confidence); (0, 0, 0) = not found.
        superpixel_frame: int64 [S], frame of each superpixel row.
        superpixel_track_id: int64 [S], track the superpixel belongs to.
        superpixel_id: int64 [S], the superpixel's identity (unique within its track, kept across frames).
        superpixel_flow_px: float32 [S, 2], its mean flow (dx, dy) from the previous frame to this one, px/frame
            (a track's first frame has no rows: there is no motion to report yet).
    """

    frame_utc_ns: np.ndarray
    size_px: tuple[int, int]
    track_frame: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    track_id: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    track_xyxy_px: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), np.float32))
    track_shoulders_px: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3), np.float32))
    superpixel_frame: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    superpixel_track_id: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    superpixel_id: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    superpixel_flow_px: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.float32))

    ARRAYS = (
        "frame_utc_ns", "track_frame", "track_id", "track_xyxy_px", "track_shoulders_px",
        "superpixel_frame", "superpixel_track_id", "superpixel_id", "superpixel_flow_px",
    )

    @property
    def frame_count(self) -> int:
        return len(self.frame_utc_ns)


class PerceptionLogBuilder:
    """Collects per-frame outputs of the front end into a :class:`PerceptionLog`.

    A live vehicle runs for hours: :meth:`forget_before` drops the rows of old frames (their UTC stamps,
    8 bytes a frame, are kept so frame numbers stay those of the whole run), and ``build(first_frame)``
    assembles only recent frames, so each window costs the same however long the run.
    """

    def __init__(self, size_px: tuple[int, int]) -> None:
        self.size_px = size_px
        self._utc_ns: list[int] = []
        self._tracks: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []
        self._superpixels: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []
        self._first_kept = 0

    def forget_before(self, frame: int) -> None:
        """Drop the track and superpixel rows of frames before ``frame``."""
        drop = max(0, min(frame, len(self._utc_ns)) - self._first_kept)
        del self._tracks[:drop]
        del self._superpixels[:drop]
        self._first_kept += drop

    def add_frame(
        self,
        utc_ns: int,
        track_id: np.ndarray,
        xyxy_px: np.ndarray,
        shoulders_px: np.ndarray,
        superpixel_track_id: np.ndarray,
        superpixel_id: np.ndarray,
        superpixel_flow_px: np.ndarray,
    ) -> int:
        """Append one frame: N tracks (ids [N], boxes [N, 4], shoulders [N, 2, 3]) and M superpixel rows
        (track ids [M], superpixel ids [M], flows [M, 2]). Returns the frame's 0-based index."""
        frame = len(self._utc_ns)
        self._utc_ns.append(int(utc_ns))
        self._tracks.append((frame, np.asarray(track_id), np.asarray(xyxy_px), np.asarray(shoulders_px)))
        self._superpixels.append(
            (frame, np.asarray(superpixel_track_id), np.asarray(superpixel_id), np.asarray(superpixel_flow_px))
        )
        return frame

    def build(self, first_frame: int = 0) -> PerceptionLog:
        """The log of every frame so far, with rows from ``first_frame`` on (and none that were forgotten).

        Windows starting at ``first_frame + max_gap_frames + 1`` or later come out exactly as from the
        whole log.
        """
        skip = max(0, first_frame - self._first_kept)
        tracks, superpixels = self._tracks[skip:], self._superpixels[skip:]

        def stack(rows: list, column: int, shape: tuple[int, ...], dtype: type) -> np.ndarray:
            parts = [np.asarray(r[column], dtype).reshape((-1, *shape)) for r in rows]
            return np.concatenate(parts) if parts else np.zeros((0, *shape), dtype)

        def frames(rows: list) -> np.ndarray:
            counts = [len(np.asarray(r[1]).reshape(-1)) for r in rows]
            return np.repeat(np.array([r[0] for r in rows], np.int64), counts)

        return PerceptionLog(
            frame_utc_ns=np.array(self._utc_ns, np.int64),
            size_px=self.size_px,
            track_frame=frames(tracks),
            track_id=stack(tracks, 1, (), np.int64),
            track_xyxy_px=stack(tracks, 2, (4,), np.float32),
            track_shoulders_px=stack(tracks, 3, (2, 3), np.float32),
            superpixel_frame=frames(superpixels),
            superpixel_track_id=stack(superpixels, 1, (), np.int64),
            superpixel_id=stack(superpixels, 2, (), np.int64),
            superpixel_flow_px=stack(superpixels, 3, (2,), np.float32),
        )


@dataclass(frozen=True)
class TrackWindow:
    """One track's features in one window of T frames.

    Attributes:
        start_frame: first frame of the window (0-based, into frames.csv).
        track_id: the track.
        v: float32 [K, T, 2], mean flow (dx, dy) px/frame per superpixel.
        b: float32 [T, 2], box (height, width) px.
        k: float32 [T, 4], (left x, left y, right x, right y) shoulders relative to the box centre, px.
        present: bool [T], frames where the track was seen or interpolated (elsewhere b and k are zero).
        superpixel_ids: int64 [K], identities of the rows of ``v``.
    """

    start_frame: int
    track_id: int
    v: np.ndarray
    b: np.ndarray
    k: np.ndarray
    present: np.ndarray
    superpixel_ids: np.ndarray


def fill_short_gaps(values: np.ndarray, observed: np.ndarray, max_gap_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation across runs of at most ``max_gap_frames`` unobserved rows between two observed rows.

    Args:
        values: float [N, D], meaningful where ``observed``.
        observed: bool [N].
        max_gap_frames: longest run of missing rows that is filled.

    Returns:
        (filled float32 [N, D], present bool [N]): observed rows kept, short gaps interpolated, all other
        rows zero.
    """
    values = np.asarray(values, np.float32)
    observed = np.asarray(observed, bool)
    count = len(observed)
    filled = np.zeros_like(values, dtype=np.float32)
    seen = np.flatnonzero(observed)
    if not len(seen):
        return filled, observed.copy()
    rows = np.arange(count)
    after = np.searchsorted(seen, rows)
    before_ok = after > 0
    after_ok = after < len(seen)
    previous = seen[np.clip(after - 1, 0, len(seen) - 1)]
    following = seen[np.clip(after, 0, len(seen) - 1)]
    in_short_gap = ~observed & before_ok & after_ok & (following - previous - 1 <= max_gap_frames)
    present = observed | in_short_gap
    for column in range(values.shape[1]):
        filled[:, column] = np.interp(rows, seen, values[seen, column])
    filled[~present] = 0
    return filled, present


def window_features(log: PerceptionLog, start_frame: int, options: FeatureOptions | None = None) -> list[TrackWindow]:
    """The features of every candidate track in the window ``[start_frame, start_frame + T)``.

    Pure: reads only ``log``. Interpolation may use sightings up to ``max_gap_frames`` outside the window,
    so a window cut from a longer log equals the same frames of any other window over them.

    Args:
        log: the front end's per-frame output.
        start_frame: 0-based first frame of the window.
        options: window length, gap and candidate rules.

    Returns:
        One :class:`TrackWindow` per track seen at least ``min_track_frames`` times in the window,
        in increasing track id.
    """
    options = options or FeatureOptions()
    length = options.window_frames
    margin = options.max_gap_frames + 1
    lo, hi = start_frame - margin, start_frame + length + margin
    span = hi - lo
    inside = slice(margin, margin + length)

    rows = np.flatnonzero((log.track_frame >= lo) & (log.track_frame < hi))
    sp_rows = np.flatnonzero((log.superpixel_frame >= lo) & (log.superpixel_frame < hi))
    out: list[TrackWindow] = []
    for track in np.unique(log.track_id[rows]):
        mine = rows[log.track_id[rows] == track]
        at = log.track_frame[mine] - lo
        observed = np.zeros(span, bool)
        observed[at] = True
        seen_inside = int(observed[inside].sum())
        if seen_inside < options.min_track_frames:
            continue
        xyxy = np.zeros((span, 4), np.float32)
        xyxy[at] = log.track_xyxy_px[mine]
        box, present = fill_short_gaps(xyxy, observed, options.max_gap_frames)
        b = np.stack([box[:, 3] - box[:, 1], box[:, 2] - box[:, 0]], axis=1)
        centre = np.stack([(box[:, 0] + box[:, 2]) / 2, (box[:, 1] + box[:, 3]) / 2], axis=1)

        k = np.zeros((span, 4), np.float32)
        shoulders = log.track_shoulders_px[mine]
        for side in range(2):
            found = np.zeros(span, bool)
            found[at] = shoulders[:, side, 2] > 0
            offset = np.zeros((span, 2), np.float32)
            offset[at] = shoulders[:, side, :2] - centre[at]
            filled, shoulder_present = fill_short_gaps(offset, found, options.max_gap_frames)
            k[:, 2 * side : 2 * side + 2] = np.where((shoulder_present & present)[:, None], filled, 0)

        v, ids = _superpixel_flows(log, sp_rows, int(track), lo, span, seen_inside, options)
        out.append(
            TrackWindow(
                start_frame=start_frame,
                track_id=int(track),
                v=v[:, inside],
                b=b[inside].astype(np.float32),
                k=k[inside],
                present=present[inside],
                superpixel_ids=ids,
            )
        )
    return out


def _superpixel_flows(
    log: PerceptionLog, sp_rows: np.ndarray, track: int, lo: int, span: int, seen_inside: int, options: FeatureOptions
) -> tuple[np.ndarray, np.ndarray]:
    mine = sp_rows[log.superpixel_track_id[sp_rows] == track]
    margin = options.max_gap_frames + 1
    inside = slice(margin, margin + options.window_frames)
    flows, ids = [], []
    for superpixel in np.unique(log.superpixel_id[mine]):
        rows = mine[log.superpixel_id[mine] == superpixel]
        at = log.superpixel_frame[rows] - lo
        observed = np.zeros(span, bool)
        observed[at] = True
        if observed[inside].sum() < options.min_superpixel_fraction * seen_inside or not observed[inside].any():
            continue
        flow = np.zeros((span, 2), np.float32)
        flow[at] = log.superpixel_flow_px[rows]
        filled, _ = fill_short_gaps(flow, observed, options.max_gap_frames)
        flows.append(filled)
        ids.append(int(superpixel))
    if not flows:
        return np.zeros((0, span, 2), np.float32), np.zeros(0, np.int64)
    return np.stack(flows), np.array(ids, np.int64)


def track_overlaps(log: PerceptionLog, start_frame: int, window_frames: int) -> dict[int, float]:
    """Per track seen in the window ``[start_frame, start_frame + window_frames)``: the largest intersection
    over union of its box with another track's box in the same frame (0.0 when it never touched one).

    Where two people's boxes overlap, a tracker can swap their identities and each track's window
    mixes both people's motion: the engine does not name such a track the rider in that window.
    """
    rows = np.flatnonzero((log.track_frame >= start_frame) & (log.track_frame < start_frame + window_frames))
    overlaps = {int(track): 0.0 for track in np.unique(log.track_id[rows])}
    rows = rows[np.argsort(log.track_frame[rows], kind="stable")]
    frames = log.track_frame[rows]
    cuts = np.flatnonzero(np.diff(frames)) + 1
    for same_frame in np.split(rows, cuts):
        if len(same_frame) < 2:
            continue
        box = log.track_xyxy_px[same_frame]
        iou = pairwise_iou(box, box)
        np.fill_diagonal(iou, 0.0)
        for track, value in zip(log.track_id[same_frame], iou.max(axis=1)):
            overlaps[int(track)] = max(overlaps[int(track)], float(value))
    return overlaps


def window_starts(frame_count: int, options: FeatureOptions | None = None) -> range:
    """Start frames 0, stride, 2·stride, ... of every whole window in ``frame_count`` frames."""
    options = options or FeatureOptions()
    return range(0, max(frame_count - options.window_frames + 1, 0), options.stride_frames)


def box_at(log: PerceptionLog, track_id: int, frame: int, scale_xy: tuple[float, float] = (1.0, 1.0)) -> tuple[float, float, float, float] | None:
    """``(x, y, w, h)`` of ``track_id`` at ``frame`` (else at its last sighting before it), px times ``scale_xy``."""
    rows = np.flatnonzero((log.track_id == track_id) & (log.track_frame <= frame))
    if not len(rows):
        return None
    x0, y0, x1, y1 = (float(v) for v in log.track_xyxy_px[rows[np.argmax(log.track_frame[rows])]])
    sx, sy = scale_xy
    return (x0 * sx, y0 * sy, (x1 - x0) * sx, (y1 - y0) * sy)


@dataclass(frozen=True)
class WindowStep:
    """One window of a perception log, cut by the one window step that live, offline and training share.

    Attributes:
        log: the log it was cut from.
        start_frame, end_frame: the window's first and last frame (inclusive).
        t0_utc_ns, t1_utc_ns: those frames' stamps: the interval whose IMU goes with the window.
        tracks: the window's candidate tracks (:func:`window_features`).
    """

    log: PerceptionLog
    start_frame: int
    end_frame: int
    t0_utc_ns: int
    t1_utc_ns: int
    tracks: list[TrackWindow]

    def boxes(self, scale_xy: tuple[float, float] = (1.0, 1.0)) -> dict[int, tuple[float, float, float, float] | None]:
        """Track id → box ``(x, y, w, h)`` at the window's last frame (:func:`box_at`), px times ``scale_xy``."""
        return {t.track_id: box_at(self.log, t.track_id, self.end_frame, scale_xy) for t in self.tracks}

    def overlaps(self) -> dict[int, float]:
        """Track id → its largest IoU with another track in the window (:func:`track_overlaps`)."""
        return track_overlaps(self.log, self.start_frame, self.end_frame - self.start_frame + 1)


def window_step(log: PerceptionLog, start_frame: int, options: FeatureOptions | None = None) -> WindowStep:
    """The window of ``log`` starting at ``start_frame``: its candidates and the UTC interval of its IMU."""
    options = options or FeatureOptions()
    end = start_frame + options.window_frames - 1
    return WindowStep(log, start_frame, end, int(log.frame_utc_ns[start_frame]), int(log.frame_utc_ns[end]),
                      window_features(log, start_frame, options))


def window_steps(log: PerceptionLog, options: FeatureOptions | None = None) -> Iterator[WindowStep]:
    """:func:`window_step` of every whole window of ``log``, in order."""
    options = options or FeatureOptions()
    for start in window_starts(log.frame_count, options):
        yield window_step(log, start, options)


def iter_windows(log: PerceptionLog, options: FeatureOptions | None = None) -> Iterator[tuple[int, list[TrackWindow]]]:
    """(start_frame, tracks) for every whole window of ``log``, in order."""
    options = options or FeatureOptions()
    for start in window_starts(log.frame_count, options):
        yield start, window_features(log, start, options)


@dataclass
class FeatureCache:
    """A feature cache file's contents: the log, its windows, and how they were made."""

    log: PerceptionLog
    windows: list[TrackWindow]
    options: FeatureOptions
    meta: dict

    def windows_starting_at(self, start_frame: int) -> list[TrackWindow]:
        return [w for w in self.windows if w.start_frame == start_frame]


def write_feature_cache(path: str | Path, log: PerceptionLog, options: FeatureOptions, meta: dict | None = None) -> FeatureCache:
    """Compute every window of ``log`` and write log + windows to ``path`` (``.npz``, see :func:`read_feature_cache`)."""
    windows = [w for _, tracks in iter_windows(log, options) for w in tracks]
    meta = dict(meta or {})
    meta.update(format=CACHE_FORMAT, size_px=list(log.size_px), options=asdict(options))
    length = options.window_frames
    offsets = np.cumsum([0] + [len(w.v) for w in windows]).astype(np.int64)
    arrays = {f"log_{name}": getattr(log, name) for name in PerceptionLog.ARRAYS}
    arrays.update(
        meta=np.array(json.dumps(meta, sort_keys=True)),
        window_start_frame=np.array([w.start_frame for w in windows], np.int64),
        window_track_id=np.array([w.track_id for w in windows], np.int64),
        window_b=np.stack([w.b for w in windows]) if windows else np.zeros((0, length, 2), np.float32),
        window_k=np.stack([w.k for w in windows]) if windows else np.zeros((0, length, 4), np.float32),
        window_present=np.stack([w.present for w in windows]) if windows else np.zeros((0, length), bool),
        window_v_offsets=offsets,
        window_v=np.concatenate([w.v for w in windows]) if windows else np.zeros((0, length, 2), np.float32),
        window_superpixel_ids=np.concatenate([w.superpixel_ids for w in windows]) if windows else np.zeros(0, np.int64),
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".partial.npz")
    np.savez_compressed(temporary, **arrays)
    temporary.replace(path)
    return FeatureCache(log, windows, options, meta)


def read_feature_cache_meta(path: str | Path) -> dict:
    """Only the ``meta`` of a feature cache (how it was made: stages, options, source), without its arrays."""
    with np.load(Path(path), allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
    if meta.get("format") != CACHE_FORMAT:
        raise ValueError(f"{path}: not a {CACHE_FORMAT} file")
    return meta


def read_feature_cache(path: str | Path) -> FeatureCache:
    """Read a cache written by :func:`write_feature_cache`.

    File layout (numpy ``.npz``), E = number of (window, track) entries, T = window frames:
    ``meta`` (JSON string: format, size_px, options, source), ``log_<name>`` for each PerceptionLog array,
    ``window_start_frame`` int64 [E], ``window_track_id`` int64 [E], ``window_b`` float32 [E, T, 2],
    ``window_k`` float32 [E, T, 4], ``window_present`` bool [E, T], ``window_v`` float32 [ΣK, T, 2] with
    entry e's superpixels at rows ``window_v_offsets[e]:window_v_offsets[e + 1]`` (int64 [E + 1]), and
    ``window_superpixel_ids`` int64 [ΣK].
    """
    with np.load(Path(path), allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
        if meta.get("format") != CACHE_FORMAT:
            raise ValueError(f"{path}: not a {CACHE_FORMAT} file")
        log = PerceptionLog(size_px=tuple(meta["size_px"]), **{n: data[f"log_{n}"] for n in PerceptionLog.ARRAYS})
        columns = {name: data[name] for name in data.files if name.startswith("window_")}
    offsets = columns["window_v_offsets"]
    windows = [
        TrackWindow(
            start_frame=int(columns["window_start_frame"][e]),
            track_id=int(columns["window_track_id"][e]),
            v=columns["window_v"][offsets[e] : offsets[e + 1]],
            b=columns["window_b"][e],
            k=columns["window_k"][e],
            present=columns["window_present"][e],
            superpixel_ids=columns["window_superpixel_ids"][offsets[e] : offsets[e + 1]],
        )
        for e in range(len(offsets) - 1)
    ]
    return FeatureCache(log, windows, FeatureOptions(**meta["options"]), meta)
