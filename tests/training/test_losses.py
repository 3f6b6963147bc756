import torch

from training.losses import triplet_with_positive_l2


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
