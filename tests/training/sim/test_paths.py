import numpy as np

from training.sim.paths import Stage, plan_person, root_motion

STAGE = Stage(tan_half_fov=np.tan(np.radians(35.0)))
FINE = np.arange(30 * 300 + 1) / 300.0


def test_walkers_leave_the_view_and_come_back() -> None:
    left_and_returned = 0
    for seed in range(10):
        rng = np.random.default_rng(seed)
        root = root_motion(rng, plan_person(rng, STAGE, 30.0, "walk", 1.3), FINE, 1.9, 1.3)
        x, y = root.xy_m[:, 0], root.xy_m[:, 1]
        in_view = np.abs(x) <= STAGE.half_width_m(y)
        left_and_returned += bool(np.any(np.diff(in_view.astype(int)) == -1) and in_view[-1]) or bool(
            np.count_nonzero(np.diff(in_view.astype(int))) >= 2
        )
        assert np.all(np.abs(x) < STAGE.half_width_m(y) + STAGE.margin_m + 4.0)
    assert left_and_returned >= 2


def test_standing_people_stay_put_and_group_members_walk_side_by_side() -> None:
    rng = np.random.default_rng(0)
    stander = root_motion(rng, plan_person(rng, STAGE, 30.0, "stand", 1.3), FINE, 1.9, 1.3)
    assert np.ptp(stander.xy_m, axis=0).max() < 0.2 and stander.amplitude.max() < 0.1
    plan = plan_person(rng, STAGE, 30.0, "walk", 1.3)
    left = root_motion(rng, plan, FINE, 1.8, 1.3, 0.35)
    right = root_motion(rng, plan, FINE, 2.0, 1.3, -0.35)
    np.testing.assert_allclose(np.linalg.norm(left.xy_m - right.xy_m, axis=1), 0.7, atol=1e-6)
    np.testing.assert_allclose(left.heading_rad, right.heading_rad, atol=0.3)


def test_stop_and_go_stops() -> None:
    rng = np.random.default_rng(2)
    root = root_motion(rng, plan_person(rng, STAGE, 30.0, "stop_and_go", 1.3), FINE, 1.9, 1.3)
    assert root.speed_mps.min() < 0.1 and root.speed_mps.max() > 1.0
