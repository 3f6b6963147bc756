import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared_proto.batch import ACCELERATION_SCALE_MPS2, Batcher, decode_batch
from shared_proto.imu.checks import ClockError, LikelyUnitsError
from shared_proto.imu.grid import SAMPLE_PERIOD_NS, concatenate
from shared_proto.imu.pipeline import ImuPipeline, PipelineOptions, join_runs, process_csv, process_recording
from shared_proto.imu.recording import read_recording_csv, read_tyrex_ios, real_recordings, write_recording_csv
from shared_proto.imu.samples import STANDARD_GRAVITY_MPS2
from shared_proto.contract import PADDED_BATCH_BYTES
from shared_proto.grant_id import GrantId
from shared_proto.sealing import BatchSealer, open_sealed_batch

from .conftest import SWINGING, TEXTING

BOOT_UTC = 1_796_000_000_000_000_000


def _synthetic_csv(path, seconds=20.0, seed=0):
    """A Core-Motion-style recording: irregular 94-100 Hz, jittery receipt times, a 2 Hz sway."""
    rng = np.random.default_rng(seed)
    times = 500.0 + np.cumsum(rng.uniform(0.0099, 0.0106, int(seconds * 97)))
    physical = 0.8 * np.stack([np.sin(2 * np.pi * 2 * times), np.cos(2 * np.pi * 1.3 * times), 0 * times], axis=1)
    rotation = 0.5 * np.stack([np.sin(2 * np.pi * 0.7 * times), 0 * times, np.cos(2 * np.pi * 1.1 * times)], axis=1)
    received = BOOT_UTC + np.rint(times * 1e9).astype(np.int64) + (rng.exponential(2e6, len(times)) + 3e5).astype(np.int64)
    received = np.maximum.accumulate(received)
    write_recording_csv(path, times, received, -physical / STANDARD_GRAVITY_MPS2, rotation)
    return times, physical, rotation


def test_process_csv_gives_the_uniform_low_passed_stream(tmp_path):
    times, physical, _ = _synthetic_csv(tmp_path / "phone.csv")
    series = process_csv(tmp_path / "phone.csv")
    assert series.period_ns == SAMPLE_PERIOD_NS and series.start_utc_ns % SAMPLE_PERIOD_NS == 0
    assert len(series) == pytest.approx((times[-1] - times[0]) * 100, abs=3)
    assert not series.gap.any()
    # Physical sign, m/s²: the 2 Hz sway comes back (the low-pass and the ~1 ms clock error
    # leave a small lag), at the right time on the UTC grid.
    truth = np.interp((series.utc_ns() - BOOT_UTC) / 1e9, times, physical[:, 0])
    assert np.corrcoef(series.acceleration_mps2[200:, 0], truth[200:])[0, 1] > 0.9  # 0.94: ~25 ms filter lag at 2 Hz


@settings(max_examples=15)
@given(chunk=st.integers(1, 400))
def test_live_pushes_in_any_chunking_equal_the_offline_result(tmp_path_factory, chunk):
    path = tmp_path_factory.mktemp("rec") / "phone.csv"
    _synthetic_csv(path, seconds=6.0, seed=3)
    offline = process_csv(path)
    recording = read_recording_csv(path)
    live = ImuPipeline()
    runs = []
    for start in range(0, len(recording), chunk):
        rows = slice(start, start + chunk)
        runs += live.push_core_motion(
            recording.seconds_since_boot[rows], recording.user_acceleration_g[rows], recording.rotation_rate_radps[rows], recording.received_utc_ns[rows]
        )
    streamed = join_runs(runs)
    assert streamed.start_utc_ns == offline.start_utc_ns
    assert np.array_equal(streamed.acceleration_mps2, offline.acceleration_mps2)
    assert np.array_equal(streamed.rotation_rate_radps, offline.rotation_rate_radps)


def test_bad_samples_inside_a_chunk_cost_nothing_around_them(tmp_path):
    _synthetic_csv(tmp_path / "phone.csv", seconds=3.0)
    recording = read_recording_csv(tmp_path / "phone.csv")
    user = recording.user_acceleration_g.copy()
    user[100] = np.nan
    user[150] = 1e4
    pipeline = ImuPipeline()
    runs = pipeline.push_core_motion(recording.seconds_since_boot, user, recording.rotation_rate_radps, recording.received_utc_ns)
    series = concatenate(runs)[0]
    assert pipeline.rejections == {"non_finite": 1, "impossible_magnitude": 1}
    assert not series.gap.any()  # one lost sample is bridged (21 ms < max_gap)


def test_unit_and_clock_mistakes_are_typed_errors():
    pipeline = ImuPipeline()
    seconds = 1.0 + np.arange(50) * 0.01
    with pytest.raises(LikelyUnitsError):
        pipeline.push_core_motion(seconds, np.tile([0.0, 0.0, 9.81], (50, 1)), np.zeros((50, 3)), BOOT_UTC + seconds * 1e9)
    with pytest.raises(ClockError):
        pipeline.push_core_motion(seconds, np.zeros((50, 3)), np.zeros((50, 3)))
    fixed = ImuPipeline(PipelineOptions(boot_utc_ns=BOOT_UTC))
    assert fixed.push_core_motion(seconds, np.zeros((50, 3)), np.zeros((50, 3)))


@pytest.mark.parametrize("name", ["Guillaume_iPhone5_NoDist_AR", "Guillaume_iPhone5_NoDist_Swinging", "Guillaume_iPhone5_NoDist_Texting", "Guillaume_Nexus5_NoDist_Texting"])
def test_every_real_recording_goes_through_the_whole_pipeline(real_imu_dir, name):
    recording = real_recordings(real_imu_dir)[name]
    series = process_recording(recording, boot_utc_ns=BOOT_UTC if "iPhone" in name else None)
    duration_s = len(series) / 100
    assert 120 < duration_s < 130
    assert series.gap.mean() < 0.01
    assert np.isfinite(series.acceleration_mps2).all() and np.isfinite(series.rotation_rate_radps).all()
    spread = np.linalg.norm(series.acceleration_mps2, axis=1).std()
    assert 0.05 < spread < 10  # hand-held motion: well above the 0.02 m/s² "insufficient" line
    # On through batching, sealing, opening and decoding: the vehicle gets the series back.
    key = os.urandom(32)
    batcher, sealer = Batcher(series.start_utc_ns), BatchSealer(key, "ride-real", GrantId.generate())
    sealed = [sealer.seal(batch).SerializeToString() for batch in batcher.push(series) + batcher.flush()]
    opened = [open_sealed_batch(payload, key, "ride-real") for payload in sealed]
    assert {batch.ByteSize() for batch in opened} <= set(PADDED_BATCH_BYTES)
    decoded = [decode_batch(batch) for batch in opened]
    assert sum(len(batch) for batch in decoded) == len(series)
    received = np.concatenate([batch.acceleration_mps2 for batch in decoded])
    assert np.abs(received - series.acceleration_mps2).max() <= ACCELERATION_SCALE_MPS2 / 2 + 1e-9


def test_sign_convention_pinned_by_the_texting_recording(real_imu_dir):
    """Newton on real data: moving up adds to the measured specific force.

    The accelerometer's magnitude |raw| is sign-free (it is |a − g| / g). Where the phone
    accelerates upwards, |raw| exceeds 1 g; so the SDK's physical acceleration, projected on
    "up" (minus the attitude's gravity direction), must rise and fall with |raw| − 1. With
    Core Motion's own sign it would anti-correlate.
    """
    recording = read_tyrex_ios(TEXTING)
    raw_g = recording.user_acceleration_g + recording.gravity_g
    series = process_recording(recording, boot_utc_ns=BOOT_UTC, options=PipelineOptions(cutoff_hz=20.0))
    at = (series.utc_ns() - BOOT_UTC) / 1e9
    up = -np.stack([np.interp(at, recording.seconds_since_boot, recording.gravity_g[:, i]) for i in range(3)], axis=1)
    up /= np.linalg.norm(up, axis=1, keepdims=True)
    vertical_mps2 = (series.acceleration_mps2 * up).sum(axis=1)
    excess_g = np.interp(at, recording.seconds_since_boot, np.linalg.norm(raw_g, axis=1) - 1.0)
    assert np.corrcoef(vertical_mps2, excess_g)[0, 1] > 0.6  # measured 0.72; the wrong sign gives -0.72


def test_sign_convention_agrees_with_the_swinging_arm(real_imu_dir):
    """Centripetal acceleration of a swinging arm points up, toward the shoulder, and grows with ω²."""
    series = process_recording(read_tyrex_ios(SWINGING), boot_utc_ns=BOOT_UTC)
    recording = read_tyrex_ios(SWINGING)
    at = (series.utc_ns() - BOOT_UTC) / 1e9
    up = -np.stack([np.interp(at, recording.seconds_since_boot, recording.gravity_g[:, i]) for i in range(3)], axis=1)
    vertical = (series.acceleration_mps2 * up).sum(axis=1)
    assert np.corrcoef(vertical, (series.rotation_rate_radps**2).sum(axis=1))[0, 1] > 0.1
