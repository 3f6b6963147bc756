import numpy as np

from training.augment import AugmentConfig, add_imu_noise, clock_shift_samples, drop_frames, fragment_track


def test_clock_shift_stays_within_offset_and_margin():
    rng = np.random.default_rng(0)
    shifts = [clock_shift_samples(rng, AugmentConfig(clock_offset_s=0.1), 90.0, margin=9) for _ in range(500)]
    assert min(shifts) == -9 and max(shifts) == 9
    narrow = [clock_shift_samples(rng, AugmentConfig(clock_offset_s=0.1), 90.0, margin=3) for _ in range(200)]
    assert max(map(abs, narrow)) == 3
    assert clock_shift_samples(rng, AugmentConfig.off(), 90.0, margin=9) == 0


def test_imu_noise_is_bounded_and_keeps_the_input():
    rng = np.random.default_rng(1)
    imu = np.zeros((450, 6), np.float32)
    noisy = add_imu_noise(rng, imu, AugmentConfig())
    assert np.all(imu == 0)
    assert 0.02 < noisy[:, :3].std() < 0.2
    assert 0.01 < noisy[:, 3:].std() < 0.04


def test_dropped_frames_keep_total_flow_and_interpolate_boxes():
    rng = np.random.default_rng(2)
    flow = rng.normal(size=(30, 2)).astype(np.float32)
    shoulders = np.tile(np.arange(30, dtype=np.float32)[:, None], (1, 4))
    box = np.tile(np.arange(30, dtype=np.float32)[:, None], (1, 2))
    new_flow, new_shoulders, new_box = drop_frames(rng, flow, shoulders, box, probability=0.3)
    assert (new_flow == 0).all(axis=1).any()
    np.testing.assert_allclose(new_flow.sum(axis=0), flow.sum(axis=0), rtol=1e-5)
    np.testing.assert_allclose(new_shoulders, shoulders)
    np.testing.assert_allclose(new_box, box)


def test_fragments_zero_a_head_or_tail():
    rng = np.random.default_rng(3)
    ones = np.ones((30, 2), np.float32), np.ones((30, 4), np.float32), np.ones((30, 2), np.float32)
    config = AugmentConfig(fragment_probability=1.0, fragment_max_fraction=0.3)
    for _ in range(20):
        flow, shoulders, box = fragment_track(rng, *ones, config)
        zero = (flow == 0).all(axis=1)
        assert 1 <= zero.sum() <= 9
        assert zero[0] or zero[-1]
        np.testing.assert_array_equal(zero, (box == 0).all(axis=1))
    assert fragment_track(rng, *ones, AugmentConfig.off())[0] is ones[0]
