"""Adapting the hit classifier to unlabelled broadcast sound (extract/hit_adapt.py, and its
use in extract/hits.py's training)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from courtnav.extract import hits
from courtnav.extract.hit_adapt import (
    DomainHead,
    adversarial_weight,
    broadcast_centres,
    reverse_gradient,
)
from courtnav.extract.hits import HitFeatureConfig, HitTrainConfig, _fit


def test_reverse_gradient_is_the_identity_forward_and_flips_backward():
    x = torch.tensor([1.0, -2.0, 3.0], requires_grad=True)
    y = reverse_gradient(x, 0.5)
    assert torch.equal(y, x)
    (y * torch.tensor([1.0, 2.0, 4.0])).sum().backward()
    assert torch.allclose(x.grad, torch.tensor([-0.5, -1.0, -2.0]))


def test_domain_head_shapes():
    assert DomainHead(128)(torch.zeros(5, 128)).shape == (5, 2)


@pytest.mark.parametrize(("progress", "expected"), [(0.0, 0.0), (-1.0, 0.0), (2.0, 0.6)])
def test_adversarial_weight_ends(progress, expected):
    assert adversarial_weight(progress, 0.6) == pytest.approx(expected, abs=1e-4)


def test_adversarial_weight_rises_to_its_weight():
    w = [adversarial_weight(p, 0.3) for p in np.linspace(0, 1, 21)]
    assert all(b > a for a, b in zip(w, w[1:], strict=False))
    assert w[5] > 0.25  # most of the way up a quarter into training


def test_broadcast_centres_take_everything_under_the_limit():
    got = broadcast_centres([3, 0, 5], 10, np.random.default_rng(0))
    assert [g.tolist() for g in got] == [[0, 1, 2], [], [0, 1, 2, 3, 4]]


def test_broadcast_centres_spread_evenly_over_the_sound():
    sizes = [60_000, 1_000, 20_000]
    got = broadcast_centres(sizes, 8_100, np.random.default_rng(1))
    assert sum(len(g) for g in got) == 8_100
    for g, n in zip(got, sizes, strict=True):
        assert np.all(np.diff(g) > 0) and (len(g) == 0 or (g[0] >= 0 and g[-1] < n))
        # An hour of sound weighs sixty times a minute.
        assert len(g) == pytest.approx(8_100 * n / sum(sizes), rel=0.1)


@pytest.mark.parametrize(("sizes", "limit"), [([3, -1], 5), ([3], 0)])
def test_broadcast_centres_reject_bad_input(sizes, limit):
    with pytest.raises(ValueError):
        broadcast_centres(sizes, limit, np.random.default_rng(0))


def _toy(n: int, seed: int):
    rng = np.random.default_rng(seed)
    dim = HitFeatureConfig().dim
    x = rng.standard_normal((n, dim)).astype(np.float32)
    return x, (x[:, 0] + x[:, 1] > 0).astype(np.int64)


def test_fit_without_weight_ignores_the_target(monkeypatch):
    """No adaptation draws nothing: the model is the one trained without a target, as
    before adaptation existed (no domain head is even made: its initialisation would draw
    from the seeded generator and change the dropout)."""

    def no_head(*args, **kwargs):
        raise AssertionError("a domain head was made without adaptation")

    monkeypatch.setattr(hits, "DomainHead", no_head)
    features = HitFeatureConfig()
    (xt, yt), (xv, yv) = _toy(600, 0), _toy(100, 1)
    target = _toy(200, 2)[0] + 1.0
    quick = HitTrainConfig(epochs=2, batch_size=64, adapt_weight=0.0)
    plain, *_, info = _fit(xt, yt, xv, yv, features, quick)
    ignored, *_, info_t = _fit(xt, yt, xv, yv, features, quick, None, target)
    for a, b in zip(plain.state_dict().values(), ignored.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    assert "adapted" not in info and "adapted" not in info_t


def test_fit_adapts_to_a_target():
    features = HitFeatureConfig()
    (xt, yt), (xv, yv) = _toy(600, 0), _toy(100, 1)
    target = _toy(200, 2)[0] + 1.0
    quick = HitTrainConfig(epochs=2, batch_size=64, adapt_weight=1.0)
    plain, *_ = _fit(xt, yt, xv, yv, features, HitTrainConfig(epochs=2, batch_size=64))
    adapted, mean, std, info = _fit(xt, yt, xv, yv, features, quick, None, target)
    assert info["adapted"]["windows"] == 200
    assert 0.0 < info["adapted"]["last_domain_loss"] < 1.0
    # The normalisation stays the labelled windows'.
    np.testing.assert_allclose(mean, xt.mean(axis=0), rtol=1e-5, atol=1e-6)
    changed = [
        not torch.equal(a, b)
        for a, b in zip(plain.state_dict().values(), adapted.state_dict().values(), strict=True)
    ]
    assert all(changed)
    assert all(np.isfinite(h).all() for h in info["history"])
