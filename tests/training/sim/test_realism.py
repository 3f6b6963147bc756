"""The realism requirement: simulated texting and swinging phones move like the real iPhone recordings."""

from pathlib import Path

import pytest

from training.sim.realism import real_stats, simulated_stats

REAL_IMU = Path(__file__).resolve().parents[3] / ".." / "shared" / "data" / "real_imu"


@pytest.mark.skipif(not (REAL_IMU / "tyrex").is_dir(), reason="shared real_imu recordings not present")
@pytest.mark.parametrize("placement", ["front", "swing"])
def test_simulated_phone_statistics_within_30_percent_of_real(placement: str) -> None:
    real = real_stats(REAL_IMU)[placement]
    simulated = simulated_stats(placement, range(8))
    errors = simulated.relative_error(real)
    assert max(errors.values()) < 0.3, (placement, simulated, real, errors)
