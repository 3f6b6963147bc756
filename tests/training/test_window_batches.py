import numpy as np

from training.augment import AugmentConfig
from training.normalisation import Normalisation
from training.triplets import TripletSampler, trainable_samples
from training.window_batches import WindowBatchSampler


def _unit_normalisation() -> Normalisation:
    return Normalisation(imu=(1.0,) * 6, flow_px=(1.0,) * 2, shoulders_px=(1.0,) * 4, box_size_px=(1.0,) * 2)


def test_an_epoch_has_every_trainable_sample_once_and_the_promised_step_count(synthetic_windows, tiny):
    windows = synthetic_windows(count=12)
    sampler = WindowBatchSampler(TripletSampler(windows, Normalisation.fit(windows), AugmentConfig(), tiny, seed=0))
    batches = list(sampler.epoch(batch_size=5))
    assert len(batches) == sampler.steps(batch_size=5)
    assert sum(b.imu.shape[0] for b in batches) == len(trainable_samples(windows)) == len(sampler)
    first = batches[0]
    assert first.imu.shape[1:] == (tiny.imu_samples, 6)
    assert [x.shape[1:] for x in first.candidates] == [(tiny.frames, 2), (tiny.frames, 4), (tiny.frames, 2)]


def test_each_target_is_paired_with_every_other_person_of_its_window(synthetic_windows, tiny):
    windows = synthetic_windows(count=6)
    sampler = WindowBatchSampler(TripletSampler(windows, _unit_normalisation(), AugmentConfig.off(), tiny, seed=1))
    trainable = trainable_samples(windows)
    for index, window_id in enumerate(sampler.window_ids):
        targets = trainable[windows.sample_window[trainable] == window_id]
        batch = sampler.batch(np.array([index]))
        tracks = windows.candidate_tracks(int(targets[0]))
        heights = batch.candidates[2][:, 0, 0].numpy()
        np.testing.assert_array_equal(heights, windows.box_size_px[tracks, 0, 0])
        for b, sample in enumerate(targets):
            np.testing.assert_array_equal(batch.imu[b].numpy(), windows.imu_window(int(sample)))
            own = int(batch.target_candidate[b])
            assert heights[own] == windows.box_size_px[windows.sample_target_track[sample], 0, 0]
            paired = batch.pair_candidate[batch.pair_sample == b].tolist()
            assert sorted(paired) == [k for k in range(len(tracks)) if k != own]
