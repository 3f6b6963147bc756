"""Random rhythms and the IMU-side rhythm detector (vehicle_sdk.gesture) on synthetic answers.

A synthetic answer is a phone raised and lowered on each beat of a rhythm (a Gaussian bump of height 10-30 cm and
width 0.12-0.2 s per beat, that rider's own size and direction with some spread from beat to beat, each beat
±80 ms off), after a reaction time of 0.5-3 s, in sensor noise of 0.05 m/s² per axis.

Run as a script to measure how often two independent random rhythms coincide (docs/matching.md):

    .venv/bin/python tests/vehicle_sdk/test_gesture.py --pairs 10000
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import pytest

from vehicle_sdk.gesture import (
    MATCH_SCORE,
    MAX_SPAN_S,
    MIN_GAP_DIFFERENCE_S,
    MIN_GAP_S,
    random_rhythm,
    rhythm_fit,
    rhythm_ms,
    rhythm_score,
)

RATE_HZ = 100.0
START_S = 1.0
SECONDS = 11.0


def synthetic_answer(rng: np.random.Generator, beats_s, *, lag_s: float | None = None, jitter_s: float = 0.08,
                     noise_mps2: float = 0.05, start_s: float = START_S, seconds: float = SECONDS):
    """[N, 3] acceleration (m/s², 100 Hz) of a phone raised on each beat, ``lag_s`` (default 0.5-3 s) after ``start_s``."""
    count = int(seconds * RATE_HZ)
    times = np.arange(count) / RATE_HZ
    lag = rng.uniform(0.5, 3.0) if lag_s is None else lag_s
    acceleration = rng.normal(0.0, noise_mps2, (count, 3))
    height, width = rng.uniform(0.1, 0.3), rng.uniform(0.12, 0.2)
    direction = rng.normal(size=3)
    for beat in np.asarray(beats_s, dtype=float):
        centre = start_s + lag + beat + rng.normal(0.0, jitter_s)
        h, s = height * rng.uniform(0.75, 1.25), width * rng.uniform(0.85, 1.15)
        d = direction / np.linalg.norm(direction) + 0.2 * rng.normal(size=3)
        x = times - centre
        bump = h * (x**2 / s**4 - 1 / s**2) * np.exp(-0.5 * x**2 / s**2)  # second derivative of a raise and lower
        acceleration += bump[:, None] * (d / np.linalg.norm(d))[None, :]
    return acceleration, lag


def test_random_rhythms_have_three_or_four_uneven_beats_within_four_seconds():
    rng = np.random.default_rng(5)
    rhythms = [random_rhythm(rng) for _ in range(500)]
    assert {len(rhythm) for rhythm in rhythms} == {3, 4}
    for rhythm in rhythms:
        gaps = np.diff(rhythm)
        assert rhythm[0] == 0.0 and rhythm[-1] <= MAX_SPAN_S
        assert gaps.min() >= MIN_GAP_S - 1e-9
        spread = np.abs(gaps[:, None] - gaps[None, :])[np.triu_indices(len(gaps), 1)]
        assert spread.min() >= MIN_GAP_DIFFERENCE_S - 1e-9
        assert rhythm_ms(rhythm)[0] == 0 and all(np.diff(rhythm_ms(rhythm)) >= 600)
    assert len({tuple(rhythm) for rhythm in rhythms}) == len(rhythms)  # never the same twice
    assert [tuple(random_rhythm(np.random.default_rng(9))) for _ in range(2)] == [tuple(random_rhythm(np.random.default_rng(9)))] * 2
    with pytest.raises(ValueError):
        random_rhythm(rng, beats=5)


def test_the_rhythm_asked_for_scores_high_and_another_random_rhythm_low():
    rng = np.random.default_rng(11)
    right, wrong = [], []
    for _ in range(200):
        asked, other = random_rhythm(rng), random_rhythm(rng)
        acceleration, lag = synthetic_answer(rng, asked)
        fit = rhythm_fit(acceleration, RATE_HZ, asked, START_S)
        assert abs(fit.lag_s - lag) < 0.3  # the reaction time is found
        right.append(fit.score)
        wrong.append(rhythm_score(acceleration, RATE_HZ, other, START_S))
    right, wrong = np.array(right), np.array(wrong)
    assert np.median(right) > 0.75 and np.median(wrong) < 0.55
    assert (right >= MATCH_SCORE).mean() > 0.8
    assert (wrong >= MATCH_SCORE).mean() < 0.1
    assert np.mean(right > wrong) > 0.95


def test_a_still_phone_a_walker_and_a_steady_waver_do_not_follow_a_rhythm():
    rng = np.random.default_rng(3)
    asked = random_rhythm(rng)
    times = np.arange(int(SECONDS * RATE_HZ)) / RATE_HZ
    still = rng.normal(0.0, 0.02, (len(times), 3))
    walking = np.stack([1.5 * np.sin(2 * np.pi * 1.9 * times), 0.8 * np.sin(2 * np.pi * 0.95 * times + 1), 0 * times], axis=1)
    waving = np.stack([3.0 * np.sin(2 * np.pi * 1.2 * times), 0 * times, 0.5 * np.cos(2 * np.pi * 1.2 * times)], axis=1)
    for acceleration in (still, walking + still, waving + still, np.zeros((len(times), 3))):
        assert rhythm_score(acceleration, RATE_HZ, asked, START_S) < MATCH_SCORE


def test_a_late_answer_and_a_window_too_short_do_not_score():
    rng = np.random.default_rng(4)
    asked = random_rhythm(rng)
    late, _ = synthetic_answer(rng, asked, lag_s=5.0, seconds=14.0)
    assert rhythm_score(late, RATE_HZ, asked, START_S) < MATCH_SCORE
    answer, _ = synthetic_answer(rng, asked, lag_s=1.0)
    assert rhythm_fit(answer[:200], RATE_HZ, asked, START_S).score == 0.0  # 2 s hold no full rhythm
    assert rhythm_fit(np.full((1100, 3), np.nan), RATE_HZ, asked, START_S).score == 0.0


def measure(pairs: int, seed: int = 2026) -> dict:
    """Scores of ``pairs`` synthetic answers against their own rhythm and against an independent random one."""
    rng = np.random.default_rng(seed)
    right, wrong, beats = np.empty(pairs), np.empty(pairs), np.empty(pairs, int)
    for index in range(pairs):
        asked, other = random_rhythm(rng), random_rhythm(rng)
        acceleration, _ = synthetic_answer(rng, asked)
        right[index] = rhythm_score(acceleration, RATE_HZ, asked, START_S)
        wrong[index] = rhythm_score(acceleration, RATE_HZ, other, START_S)
        beats[index] = len(asked) * 10 + len(other)
    return {"right": right, "wrong": wrong, "beats": beats}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="How often two independent random rhythms coincide (synthetic answers).")
    parser.add_argument("--pairs", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args(argv)
    result = measure(args.pairs, args.seed)
    right, wrong, beats = result["right"], result["wrong"], result["beats"]
    print(f"{args.pairs} pairs, seed {args.seed}; right rhythm: median {np.median(right):.3f}, 1st/5th percentile "
          f"{np.percentile(right, 1):.3f}/{np.percentile(right, 5):.3f}; other rhythm: median {np.median(wrong):.3f}, "
          f"95th/99th {np.percentile(wrong, 95):.3f}/{np.percentile(wrong, 99):.3f}")
    for threshold in (0.6, 0.65, 0.7, 0.75, 0.8):
        mark = " (MATCH_SCORE)" if threshold == MATCH_SCORE else ""
        print(f"threshold {threshold:.2f}{mark}: answer missed {np.mean(right < threshold):.4f}, "
              f"coincidence {np.mean(wrong >= threshold):.4f} ({int(np.sum(wrong >= threshold))} of {len(wrong)})")
    for asked in (3, 4):
        for other in (3, 4):
            chosen = beats == asked * 10 + other
            print(f"  answer of {asked} beats scored against {other}: coincidence at {MATCH_SCORE} "
                  f"{np.mean(wrong[chosen] >= MATCH_SCORE):.4f} of {int(chosen.sum())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
