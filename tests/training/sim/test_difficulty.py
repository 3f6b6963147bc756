import numpy as np

from training.evaluation import score
from training.sim.difficulty import rhythm_distances


def test_rhythm_check_scores_every_sample(synthetic_windows) -> None:
    windows = synthetic_windows(6, 1)
    distances = rhythm_distances(windows)
    assert len(distances) == windows.sample_count
    assert all(np.all((d >= 0) & (d <= 2)) for d in distances)
    assert sum(score(windows, distances).total.values()) > 0
