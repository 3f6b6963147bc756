from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vehicle_sdk.features import (
    FeatureOptions,
    PerceptionLogBuilder,
    fill_short_gaps,
    iter_windows,
    read_feature_cache,
    track_overlaps,
    window_features,
    window_starts,
    write_feature_cache,
)

OPTIONS = FeatureOptions(window_frames=10, stride_frames=5, max_gap_frames=2)


def _log(frames: int, seen: dict[int, list[int]], superpixels: dict[int, list[int]] | None = None):
    """Track id -> frames seen; box of track n at frame f is x 10f..10f+20n, y 0..40+n; shoulders at
    centre ± (5, -10); superpixel s of track n moves (s, f) px/frame."""
    builder = PerceptionLogBuilder((691, 389))
    for f in range(frames):
        ids = [n for n, fs in seen.items() if f in fs]
        boxes = [[10 * f, 0, 10 * f + 20 * n, 40 + n] for n in ids]
        shoulders = []
        for (x0, y0, x1, y1) in boxes:
            cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
            shoulders.append([[cx - 5, cy - 10, 0.9], [cx + 5, cy - 10, 0.8]])
        sp_track, sp_id, sp_flow = [], [], []
        for n in ids:
            for s in (superpixels or {}).get(n, []):
                sp_track.append(n)
                sp_id.append(s)
                sp_flow.append([s, f])
        builder.add_frame(1_000 + f, ids, boxes, np.array(shoulders).reshape(-1, 2, 3), sp_track, sp_id, sp_flow)
    return builder.build()


def test_a_fully_seen_track_gives_box_size_shoulder_offsets_and_superpixel_flow() -> None:
    log = _log(12, {2: list(range(12))}, {2: [0, 1]})
    (track,) = window_features(log, 1, OPTIONS)
    assert track.track_id == 2 and track.start_frame == 1
    assert track.v.shape == (2, 10, 2) and track.b.shape == (10, 2) and track.k.shape == (10, 4)
    np.testing.assert_allclose(track.b, np.tile([42, 40], (10, 1)))
    np.testing.assert_allclose(track.k, np.tile([-5, -10, 5, -10], (10, 1)))
    np.testing.assert_allclose(track.v[1, :, 0], 1)
    np.testing.assert_allclose(track.v[0, :, 1], np.arange(1, 11))
    assert track.present.all() and track.superpixel_ids.tolist() == [0, 1]


def test_short_gaps_are_interpolated_and_out_of_view_frames_are_zero() -> None:
    seen = [0, 1, 2, 5, 6]  # gap 3-4 (2 frames) is short; 7-9 out of view
    log = _log(10, {1: seen}, {1: [0]})
    (track,) = window_features(log, 0, OPTIONS)
    assert track.present.tolist() == [True] * 7 + [False] * 3
    np.testing.assert_allclose(track.v[0, 3:5, 1], [3, 4])  # flow (0, f) interpolated
    assert not track.b[7:].any() and not track.k[7:].any() and not track.v[:, 7:].any()
    np.testing.assert_allclose(track.b[:7], np.tile([41, 20], (7, 1)))


def test_a_long_gap_is_zero_not_interpolated() -> None:
    log = _log(10, {1: [0, 1, 6, 7, 8, 9]})
    (track,) = window_features(log, 0, OPTIONS)
    assert track.present.tolist() == [True, True, False, False, False, False, True, True, True, True]
    assert not track.b[2:6].any()
    assert track.v.shape == (0, 10, 2)


def test_interpolation_uses_sightings_just_outside_the_window() -> None:
    log = _log(20, {1: [0, 1, 2, 3, 4, 7, 8]})
    (track,) = window_features(log, 5, OPTIONS)
    assert track.present[:2].all() and not track.present[4:].any()


def test_a_missing_shoulder_is_interpolated_over_short_gaps_and_zero_otherwise() -> None:
    log = _log(10, {1: list(range(10))})
    log.track_shoulders_px[3, 0] = 0  # left shoulder lost at frame 3: interpolated
    log.track_shoulders_px[5:, 1] = 0  # right shoulder lost from frame 5 on: zero
    (track,) = window_features(log, 0, OPTIONS)
    np.testing.assert_allclose(track.k[3, :2], [-5, -10])
    assert not track.k[5:, 2:].any() and track.k[:5, 2:].all()


def test_short_lived_superpixels_are_dropped_and_tracks_below_the_minimum_skipped() -> None:
    log = _log(10, {1: list(range(10)), 2: [9]}, {1: [0]})
    sp = log.superpixel_frame < 3
    log.superpixel_id[sp] = 9  # superpixel 9 lives 3 of 10 frames: below the 0.5 fraction
    options = FeatureOptions(window_frames=10, stride_frames=5, max_gap_frames=2, min_track_frames=2)
    (track,) = window_features(log, 0, options)
    assert track.track_id == 1 and track.superpixel_ids.tolist() == [0]


def test_window_starts_follow_the_stride_and_only_whole_windows_count() -> None:
    assert list(window_starts(24, OPTIONS)) == [0, 5, 10]
    assert list(window_starts(9, OPTIONS)) == []
    assert list(window_starts(300)) == list(range(0, 151, 20))


@settings(max_examples=60)
@given(st.lists(st.booleans(), min_size=1, max_size=40), st.integers(0, 5))
def test_fill_short_gaps_keeps_observations_and_zeroes_what_it_does_not_fill(observed: list[bool], gap: int) -> None:
    observed_arr = np.array(observed)
    values = np.arange(len(observed), dtype=np.float32)[:, None] + 1
    filled, present = fill_short_gaps(values, observed_arr, gap)
    assert present[observed_arr].all()
    np.testing.assert_allclose(filled[observed_arr], values[observed_arr])
    assert not filled[~present].any()
    np.testing.assert_allclose(filled[present], values[present])  # a linear ramp interpolates exactly


def test_cache_round_trip_keeps_every_window(tmp_path: Path) -> None:
    log = _log(22, {1: list(range(22)), 4: list(range(5, 22))}, {1: [0, 1, 2], 4: [7]})
    written = write_feature_cache(tmp_path / "out" / "features.npz", log, OPTIONS, {"source": "test"})
    cache = read_feature_cache(tmp_path / "out" / "features.npz")
    assert cache.options == OPTIONS and cache.meta["source"] == "test"
    assert [(w.start_frame, w.track_id) for w in cache.windows] == [(w.start_frame, w.track_id) for w in written.windows]
    expected = [w for _, ws in iter_windows(log, OPTIONS) for w in ws]
    for got, want in zip(cache.windows, expected):
        np.testing.assert_array_equal(got.v, want.v)
        np.testing.assert_array_equal(got.k, want.k)
        np.testing.assert_array_equal(got.superpixel_ids, want.superpixel_ids)
    assert [w.track_id for w in cache.windows_starting_at(10)] == [1, 4]
    np.testing.assert_array_equal(cache.log.track_xyxy_px, log.track_xyxy_px)


def test_reading_a_foreign_npz_raises(tmp_path: Path) -> None:
    np.savez(tmp_path / "x.npz", meta=np.array('{"format": "other"}'))
    with pytest.raises(ValueError):
        read_feature_cache(tmp_path / "x.npz")


def test_a_log_built_from_recent_frames_gives_the_same_windows_and_forgetting_frees_rows() -> None:
    full = _log(40, {1: [f for f in range(40) if f % 7], 2: list(range(10, 40))}, {1: [0, 1], 2: [3]})
    builder = PerceptionLogBuilder(full.size_px)
    for f in range(40):
        rows = full.track_frame == f
        sp = full.superpixel_frame == f
        builder.add_frame(full.frame_utc_ns[f], full.track_id[rows], full.track_xyxy_px[rows], full.track_shoulders_px[rows],
                          full.superpixel_track_id[sp], full.superpixel_id[sp], full.superpixel_flow_px[sp])
    start = 25
    first = start - OPTIONS.max_gap_frames - 1
    builder.forget_before(first)
    recent = builder.build(first)
    assert recent.frame_count == 40 and recent.track_frame.min() == first
    got_windows, want_windows = window_features(recent, start, OPTIONS), window_features(full, start, OPTIONS)
    assert len(got_windows) == len(want_windows) == 2
    for got, want in zip(got_windows, want_windows):
        assert got.track_id == want.track_id
        np.testing.assert_array_equal(got.b, want.b)
        np.testing.assert_array_equal(got.k, want.k)
        np.testing.assert_array_equal(got.v, want.v)
    assert len(builder.build().track_frame) == len(recent.track_frame)


def _boxes_log(boxes_by_frame: list[dict[int, list[float]]]):
    builder = PerceptionLogBuilder((691, 389))
    for f, boxes in enumerate(boxes_by_frame):
        ids = list(boxes)
        builder.add_frame(1_000 + f, ids, [boxes[i] for i in ids], np.zeros((len(ids), 2, 3)), [], [], [])
    return builder.build()


def test_track_overlaps_give_each_track_its_largest_iou_with_another_inside_the_window() -> None:
    apart = {1: [0, 0, 10, 10], 2: [50, 0, 60, 10]}
    touching = {1: [0, 0, 10, 10], 2: [5, 0, 15, 10], 3: [200, 0, 210, 10]}   # IoU of 1 and 2 = 50 / 150
    log = _boxes_log([apart, touching, apart, apart])
    overlaps = track_overlaps(log, 0, 4)
    assert overlaps[1] == pytest.approx(1 / 3) and overlaps[2] == pytest.approx(1 / 3) and overlaps[3] == 0.0
    assert track_overlaps(log, 2, 2) == {1: 0.0, 2: 0.0}
