import torch

from training.losses import triplet_with_positive_l2, window_triplet_with_positive_l2


def _embedding(value: float) -> torch.Tensor:
    return torch.full((1, 5, 2), value) / 2**0.5


def test_hinge_is_zero_when_the_negative_is_beyond_the_margin():
    terms = triplet_with_positive_l2(_embedding(0.0), _embedding(0.5), _embedding(3.0), margin_kappa=1.0, positive_weight=0.0)
    assert terms.triplet.item() == 0.0
    assert terms.active_fraction.item() == 0.0
    torch.testing.assert_close(terms.positive, torch.tensor(0.5))


def test_total_is_hinge_plus_weighted_positive_distance():
    terms = triplet_with_positive_l2(_embedding(0.0), _embedding(1.0), _embedding(1.5), margin_kappa=1.0, positive_weight=0.5)
    torch.testing.assert_close(terms.triplet, torch.tensor(0.5))
    torch.testing.assert_close(terms.total, torch.tensor(0.5 + 0.5 * 1.0))


def test_gradient_pulls_positive_in_and_pushes_negative_out():
    imu = torch.zeros(1, 5, 2)
    pos = torch.full((1, 5, 2), 0.5, requires_grad=True)
    neg = torch.full((1, 5, 2), 0.6, requires_grad=True)
    triplet_with_positive_l2(imu, pos, neg, 1.0, 0.1).total.backward()
    assert (pos.grad > 0).all()
    assert (neg.grad < 0).all()


def _window_loss(d_pos: float, d_negs: list[float], tau: float, margin: float = 1.0):
    """One sample whose target and negatives sit at the given distances from its IMU embedding."""
    imu = torch.zeros(1, 5, 2)
    candidates = torch.cat([_embedding(d_pos)] + [_embedding(d) for d in d_negs])
    pairs = torch.arange(1, len(d_negs) + 1)
    return window_triplet_with_positive_l2(imu, candidates, torch.zeros(len(d_negs), dtype=torch.int64), pairs,
                                           torch.tensor([0]), margin, 0.0, tau)


def test_window_loss_with_one_negative_is_the_paper_triplet():
    for tau in (0.1, 1.0, 10.0):
        terms = _window_loss(1.0, [1.5], tau)
        torch.testing.assert_close(terms.triplet, torch.tensor(0.5))


def test_window_loss_softmin_goes_from_nearest_to_mean_negative():
    cold = _window_loss(1.0, [1.2, 3.0, 5.0], tau=1e-3)
    torch.testing.assert_close(cold.triplet, torch.tensor(0.8), atol=5e-3, rtol=0)
    hot = _window_loss(1.0, [1.2, 3.0, 5.0], tau=1e3)
    torch.testing.assert_close(hot.triplet, torch.tensor(0.0), atol=1e-3, rtol=0)
    between = _window_loss(1.0, [1.2, 3.0, 5.0], tau=0.5)
    assert 0.0 < between.triplet.item() < 0.8


def test_window_loss_pushes_the_nearest_negative_hardest():
    imu = torch.zeros(1, 5, 2)
    candidates = torch.cat([_embedding(1.0), _embedding(1.2), _embedding(2.0)]).requires_grad_(True)
    window_triplet_with_positive_l2(imu, candidates, torch.tensor([0, 0]), torch.tensor([1, 2]), torch.tensor([0]),
                                    1.0, 0.0, 0.5).total.backward()
    assert (candidates.grad[0] > 0).all()
    assert (candidates.grad[1] < 0).all() and (candidates.grad[2] < 0).all()
    assert candidates.grad[1].abs().sum() > candidates.grad[2].abs().sum()


def test_window_loss_keeps_samples_apart():
    """Two samples in one batch: each is scored against its own negatives only."""
    imu = torch.zeros(2, 5, 2)
    candidates = torch.cat([_embedding(1.0), _embedding(5.0), _embedding(1.0), _embedding(1.5)])
    terms = window_triplet_with_positive_l2(imu, candidates, torch.tensor([0, 1]), torch.tensor([1, 3]),
                                            torch.tensor([0, 2]), 1.0, 0.0, 0.5)
    torch.testing.assert_close(terms.triplet, torch.tensor(0.25))
    torch.testing.assert_close(terms.active_fraction, torch.tensor(0.5))


def test_both_losses_leave_out_the_steps_a_candidate_is_out_of_view():
    imu = torch.zeros(1, 5, 2)
    positive = _embedding(0.5).clone()
    positive[:, 3:] = 9.0  # after the positive left the view
    steps = torch.tensor([[True, True, True, False, False]])
    everywhere = torch.ones(1, 5, dtype=torch.bool)
    one = triplet_with_positive_l2(imu, positive, _embedding(3.0), 1.0, 0.0, steps, everywhere)
    assert one.triplet.item() == 0.0
    assert triplet_with_positive_l2(imu, positive, _embedding(3.0), 1.0, 0.0).triplet.item() > 0.0
    window = window_triplet_with_positive_l2(imu, torch.cat([positive, _embedding(3.0)]), torch.tensor([0]),
                                             torch.tensor([1]), torch.tensor([0]), 1.0, 0.0, 0.5,
                                             torch.cat([steps, everywhere]))
    assert window.triplet.item() == 0.0
