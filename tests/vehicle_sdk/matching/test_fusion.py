"""The learned distances fused with the physics cue: no absolute scale counts, a clear lead counts more than a
slight one, and the vehicle's window-by-window form follows the set form."""

import numpy as np
import pytest

from vehicle_sdk.matching.fusion import FusionOptions, OnlineFusion, RunningScale, fuse, pooled_spread


def test_rows_are_centred_within_their_window_and_scaled_over_the_set():
    assert pooled_spread([np.array([1.0, 3.0]), np.array([5.0, 5.0, 8.0])]) == pytest.approx(np.sqrt((1 + 1 + 1 + 1 + 4) / 5))
    assert pooled_spread([np.array([-1.0, 1.0]), np.array([4.0, 0.0])]) == pytest.approx(np.sqrt(2.5))
    assert pooled_spread([np.zeros(3), np.zeros(1)]) == 1.0


def test_a_shift_of_any_window_or_a_stretch_of_all_learned_distances_changes_no_ranking():
    ours = [np.array([0.9, 0.2, 0.5]), np.array([0.3, 0.1])]
    cue = [np.array([0.1, 0.6, 0.4]), np.array([0.8, 0.2])]
    moved = [5.0 + 40.0 * ours[0], -3.0 + 40.0 * ours[1]]
    for a, b in zip(fuse(ours, cue), fuse(moved, cue)):
        assert np.allclose(a - a.mean(), b - b.mean())


def test_the_firmer_lead_decides_also_between_two():
    ours = [np.array([0.48, 0.52]), np.array([0.1, 0.9])]
    cue = [np.array([0.9, 0.1]), np.array([0.6, 0.4])]
    fused = fuse(ours, cue)
    assert np.argmin(fused[0]) == 1  # ours barely leans to 0, the cue firmly to 1
    assert np.argmin(fused[1]) == 0  # ours firmly to 0, the cue mildly to 1
    assert [int(np.argmin(row)) for row in fuse(ours, cue, physics_weight=0.0)] == [0, 0]


def test_mismatched_rows_are_refused():
    with pytest.raises(ValueError, match="rows"):
        fuse([np.zeros(2)], [])
    with pytest.raises(ValueError, match="window 0"):
        fuse([np.zeros(2)], [np.zeros(3)])


def test_a_running_scale_starts_at_its_prior_and_moves_to_what_it_sees():
    scale = RunningScale(level=1.0, spread=2.0, prior_distances=2)
    assert (scale.level, scale.spread) == pytest.approx((1.0, 2.0))
    scale.add([4.0])  # a lone candidate: nothing to compare, and it may be the carrier
    assert (scale.level, scale.spread) == pytest.approx((1.0, 2.0))
    scale.add([-1.0, 1.0, 3.0])  # the level leaves out the window's nearest
    assert scale.level == pytest.approx((2 * 1.0 + 1.0 + 3.0) / 4)
    assert scale.spread == pytest.approx(np.sqrt((2 * 4.0 + 8.0) / 5))
    assert (RunningScale().level, RunningScale().spread) == (0.0, 1.0)


def test_a_rider_alone_in_view_for_long_keeps_its_distance():
    online = OnlineFusion(FusionOptions(learned_level=2.6, learned_spread=0.7, physics_level=0.86, physics_spread=0.11,
                                        prior_distances=200))
    first = online.fuse({7: 1.6}, {7: 0.01})
    for _ in range(2000):
        last = online.fuse({7: 1.6}, {7: 0.01})
    assert last == pytest.approx(first)


def test_a_window_of_a_phone_that_barely_moved_is_fused_without_joining_the_scale():
    online = OnlineFusion(FusionOptions())
    online.fuse({1: 0.0, 2: 2.0}, {1: 0.0, 2: 1.0})
    before = online.fuse({1: 0.0, 2: 2.0}, {1: 0.0, 2: 1.0}, pool=False)
    online.fuse({1: 50.0, 2: 90.0}, {1: 0.0, 2: 1.0}, pool=False)
    assert online.fuse({1: 0.0, 2: 2.0}, {1: 0.0, 2: 1.0}, pool=False) == pytest.approx(before)


def test_online_fusion_with_a_firm_prior_standardises_under_those_levels_and_spreads():
    learned = [{1: 0.2, 2: 0.9}, {1: 0.5, 2: 0.4, 3: 0.7}]
    physics = [{1: 0.8, 2: 0.1}, {1: 0.3, 2: 0.6, 3: 0.9}]
    online = OnlineFusion(FusionOptions(physics_weight=0.5, learned_level=0.6, learned_spread=0.3, physics_level=0.7,
                                        physics_spread=0.2, prior_distances=10**9))
    for ours, cue in zip(learned, physics):
        fused = online.fuse(ours, cue)
        assert fused == pytest.approx({t: (ours[t] - 0.6) / 0.3 + 0.5 * (cue[t] - 0.7) / 0.2 for t in ours}, abs=1e-6)


def test_a_world_that_shifts_and_stretches_every_learned_distance_reads_the_same():
    rng = np.random.default_rng(4)
    windows = [(dict(enumerate(rng.uniform(0.2, 1.5, 4))), dict(enumerate(rng.uniform(0.0, 1.0, 4)))) for _ in range(30)]
    here, there = OnlineFusion(FusionOptions()), OnlineFusion(FusionOptions())
    for learned, physics in windows:
        a = here.fuse(learned, physics)
        b = there.fuse({t: 3.0 + 25.0 * d for t, d in learned.items()}, physics)
        assert b == pytest.approx(a)


def test_online_fusion_without_a_prior_takes_its_scale_from_the_windows_and_skips_non_finite_tracks():
    online = OnlineFusion(FusionOptions())
    first = online.fuse({1: 10.0, 2: 30.0}, {1: 0.5, 2: 0.1})
    # Each method's lead is one of its own spreads: with equal say they cancel, whatever the units.
    assert first[1] == pytest.approx(first[2])
    assert set(online.fuse({1: float("nan"), 2: 1.0}, {1: 0.5, 2: 0.2})) == {2}


def test_options_are_checked():
    with pytest.raises(ValueError):
        FusionOptions(physics_weight=-1.0)
    with pytest.raises(ValueError):
        FusionOptions(learned_spread=0.0)
    with pytest.raises(ValueError):
        FusionOptions(prior_distances=5)
