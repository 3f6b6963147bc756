from training.baselines.flow_regression import train_flow_regression
from training.config import EncoderConfig, TrainConfig
from training.evaluation import random_guess, score


def test_regressed_flow_beats_guessing_on_synthetic_windows(synthetic_windows, tiny):
    train_windows, test_windows = synthetic_windows(count=150, seed=3), synthetic_windows(count=40, seed=4)
    baseline = train_flow_regression(
        train_windows, tiny, EncoderConfig(hidden_size=16, imu_conv_channels=8),
        TrainConfig(epochs=15, batch_size=32, learning_rate=1e-2, threads=1), progress=False,
    )
    distances = baseline.distances(test_windows)
    assert [len(d) for d in distances] == [len(test_windows.candidate_tracks(q)) for q in range(test_windows.sample_count)]
    assert score(test_windows, distances).pooled() > random_guess(test_windows).pooled() + 0.1
