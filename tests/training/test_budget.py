import pytest

from training.budget import BudgetPlan, check_budget, plan_epochs


def test_the_plan_is_the_most_whole_epochs_that_fit_in_what_is_left():
    # 100 steps of 0.3 s and a 10 s validation: 40 s an epoch; 3 600 s less 30 s spent leaves 89 whole epochs.
    assert plan_epochs(3600.0, 30.0, 0.3, 100, 10.0, 200) == 89
    assert plan_epochs(3600.0, 30.0, 0.3, 100, 10.0, 20) == 20


def test_a_budget_too_small_for_one_epoch_still_plans_one():
    assert plan_epochs(10.0, 9.0, 0.3, 100, 10.0, 20) == 1
    assert plan_epochs(10.0, 12.0, 0.3, 100, 10.0, 20) == 1


def test_the_plan_reports_its_expected_total():
    plan = BudgetPlan(budget_s=600.0, probe_s=5.0, step_s=0.5, validation_s=15.0, steps_per_epoch=50, epochs=10)
    assert plan.planned_s == pytest.approx(5.0 + 10 * 40.0)
    assert plan.to_json()["planned_s"] == 405.0 and plan.to_json()["epochs"] == 10


@pytest.mark.parametrize("budget_s", [0.0, -1.0, float("nan"), float("inf")])
def test_a_budget_must_be_a_positive_number_of_seconds(budget_s):
    with pytest.raises(ValueError, match="budget"):
        check_budget(budget_s)
    check_budget(None)
