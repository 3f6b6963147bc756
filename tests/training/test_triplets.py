import numpy as np

from training.augment import AugmentConfig
from training.normalisation import Normalisation
from training.triplets import TripletSampler, trainable_samples


def test_batches_cover_every_trainable_sample_once_per_epoch(synthetic_windows, tiny):
    windows = synthetic_windows(count=12)
    sampler = TripletSampler(windows, Normalisation.fit(windows), AugmentConfig(), tiny, seed=0)
    batches = list(sampler.epoch(batch_size=5))
    assert sum(b.imu.shape[0] for b in batches) == len(trainable_samples(windows)) == len(sampler)
    first = batches[0]
    assert first.imu.shape[1:] == (tiny.imu_samples, 6)
    assert [x.shape[1:] for x in first.positive] == [(tiny.frames, 2), (tiny.frames, 4), (tiny.frames, 2)]


def test_negative_is_another_person_of_the_same_window(synthetic_windows, tiny):
    windows = synthetic_windows(count=6)
    norm = Normalisation(imu=(1.0,) * 6, flow_px=(1.0,) * 2, shoulders_px=(1.0,) * 4, box_size_px=(1.0,) * 2)
    sampler = TripletSampler(windows, norm, AugmentConfig.off(), tiny, seed=1)
    for q in sampler.samples:
        batch = sampler.batch(np.array([q]))
        candidates = windows.candidate_tracks(q)
        target = windows.sample_target_track[q]
        box_heights = windows.box_size_px[candidates, 0, 0]
        negative_height = batch.negative[2][0, 0, 0].item()
        assert negative_height in box_heights
        assert negative_height != windows.box_size_px[target, 0, 0]
        np.testing.assert_array_equal(batch.imu[0].numpy(), windows.imu_window(q))


def test_hard_negative_picker_is_used(synthetic_windows, tiny):
    windows = synthetic_windows(count=4)
    norm = Normalisation.fit(windows)
    chosen = {q: [t for t in windows.candidate_tracks(q) if t != windows.sample_target_track[q]][-1] for q in range(windows.sample_count)}
    sampler = TripletSampler(windows, norm, AugmentConfig.off(), tiny, seed=2,
                             nearest_negative=lambda samples: np.array([chosen[int(q)] for q in samples]))
    for q in sampler.samples:
        batch = sampler.batch(np.array([q]))
        expected = windows.box_size_px[chosen[int(q)], 0, 0] / norm.box_size_px[0]
        assert abs(batch.negative[2][0, 0, 0].item() - expected) < 1e-5


def test_a_hard_fraction_gives_the_hardest_negative_to_about_that_share(synthetic_windows, tiny):
    windows = synthetic_windows(count=12)
    norm = Normalisation(imu=(1.0,) * 6, flow_px=(1.0,) * 2, shoulders_px=(1.0,) * 4, box_size_px=(1.0,) * 2)
    chosen = {q: [t for t in windows.candidate_tracks(q) if t != windows.sample_target_track[q]][-1]
              for q in range(windows.sample_count)}
    sampler = TripletSampler(windows, norm, AugmentConfig.off(), tiny, seed=3,
                             nearest_negative=lambda samples: np.array([chosen[int(q)] for q in samples]),
                             hard_fraction=0.5)
    hits = total = 0
    for _ in range(40):
        for q in sampler.samples:
            batch = sampler.batch(np.array([q]))
            total += 1
            hits += batch.negative[2][0, 0, 0].item() == windows.box_size_px[chosen[int(q)], 0, 0]
    # A random negative may be the hardest one too: among 2 or more others, at least half of the rest.
    assert 0.5 < hits / total < 0.9
