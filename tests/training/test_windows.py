import numpy as np
import pytest

from training.config import WindowConfig
from training.windows import TrackFeatures, Window, WindowSet



def test_packing_keeps_rows_of_each_window_together(synthetic_windows, tiny):
    windows = synthetic_windows(count=5)
    assert windows.frames == tiny.frames
    assert windows.imu.shape[1:] == (tiny.imu_samples + 2 * tiny.margin_samples, 6)
    for q in range(windows.sample_count):
        candidates = windows.candidate_tracks(q)
        assert windows.sample_target_track[q] in candidates
        assert np.all(windows.track_window[candidates] == windows.sample_window[q])
    for track in range(windows.shoulders_px.shape[0]):
        assert np.all(windows.superpixel_track[windows.superpixel_rows(track)] == track)


def test_imu_window_shifts_within_the_margin(synthetic_windows, tiny):
    windows = synthetic_windows(count=1)
    m = windows.margin_samples
    assert windows.imu_window(0).shape == (tiny.imu_samples, 6)
    np.testing.assert_array_equal(windows.imu_window(0, -m), windows.imu[0, : tiny.imu_samples])
    np.testing.assert_array_equal(windows.imu_window(0, 2)[0], windows.imu[0, m + 2])


def test_still_carrier_is_flagged_low_motion(make_window, tiny):
    rng = np.random.default_rng(0)
    windows = WindowSet.from_windows([make_window(rng, 3), make_window(rng, 3, still_carrier=True)], tiny)
    assert windows.sample_low_motion.tolist() == [False, True]


def test_a_still_carrier_with_a_sample_that_is_not_finite_stays_low_motion(make_window, tiny):
    """The vehicle's motion rule (shared_proto.imu.motion): a NaN row is no measurement, so it cannot make a
    still phone count as moving (the old training copy took NaN's std and called the window moving)."""
    rng = np.random.default_rng(0)
    window = make_window(rng, 3, still_carrier=True)
    device = next(iter(window.imu_by_device))
    imu = window.imu_by_device[device].copy()
    imu[tiny.margin_samples + 5, :3] = np.nan
    window = Window(window.scene, window.start_frame, window.tracks, {**window.imu_by_device, device: imu},
                    window.carrier_by_device)
    assert WindowSet.from_windows([window], tiny).sample_low_motion.tolist() == [True]


def test_tracks_without_superpixels_are_dropped_and_their_carrier_gives_no_sample(make_window, tiny):
    rng = np.random.default_rng(1)
    window = make_window(rng, 3)
    empty = TrackFeatures(10, np.zeros((0, tiny.frames, 2), np.float32), window.tracks[0].shoulders_px, window.tracks[0].box_size_px)
    windows = WindowSet.from_windows([Window("s", 0, (empty, *window.tracks[1:]), window.imu_by_device, window.carrier_by_device)], tiny)
    assert windows.window_tracks.tolist() == [[0, 2]]
    assert windows.sample_count == 0


def test_wrong_shapes_are_rejected(make_window):
    rng = np.random.default_rng(2)
    window = make_window(rng, 2)
    with pytest.raises(ValueError, match="flow_px"):
        WindowSet.from_windows([window], WindowConfig(frames=40))


def test_save_load_and_concatenate_round_trip(synthetic_windows, tmp_path):
    a, b = synthetic_windows(count=3, seed=1), synthetic_windows(count=4, seed=2)
    a.save(tmp_path / "a.npz")
    loaded = WindowSet.load(tmp_path / "a.npz")
    for name, value in a.__dict__.items():
        np.testing.assert_array_equal(getattr(loaded, name), value)
    joined = WindowSet.concatenate([loaded, b])
    assert joined.sample_count == a.sample_count + b.sample_count
    q = a.sample_count
    np.testing.assert_array_equal(
        joined.flow_px[joined.superpixel_rows(joined.sample_target_track[q])],
        b.flow_px[b.superpixel_rows(b.sample_target_track[0])],
    )
    assert len(joined.candidate_tracks(q)) == len(b.candidate_tracks(0))


def test_subset_keeps_windows_and_drops_samples(synthetic_windows):
    windows = synthetic_windows(count=4)
    keep = np.zeros(windows.sample_count, bool)
    keep[1] = True
    subset = windows.subset_samples(keep)
    assert subset.sample_count == 1
    np.testing.assert_array_equal(subset.candidate_tracks(0), windows.candidate_tracks(1))
