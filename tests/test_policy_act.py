"""ACT: the transformer CVAE planner, its losses, files, and temporal ensembling."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import courtnav.policy
from courtnav.data.windows import WindowConfig
from courtnav.policy import TrainConfig, make_policy
from courtnav.policy.act import (
    ACTNet,
    ACTParams,
    ACTPolicy,
    TemporalEnsembler,
    kl_to_standard_normal,
    masked_l1,
    temporal_ensemble,
)
from test_policy_diffusion import SMALL_WINDOW, landing_windows, rmse

SMALL_NET = {
    "d_model": 32,
    "n_heads": 2,
    "feedforward": 64,
    "cvae_layers": 1,
    "encoder_layers": 1,
    "decoder_layers": 1,
    "dropout": 0.0,
    "latent": 8,
}


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def trained() -> ACTPolicy:
    policy = make_policy(
        "act",
        SMALL_WINDOW,
        seed=0,
        train=TrainConfig(steps=200, batch_size=64, lr=3e-3),
        **SMALL_NET,
    )
    policy.fit(landing_windows(1000, 0))
    return policy


@pytest.fixture(scope="module")
def test_windows():
    return landing_windows(200, 2)


# --- params and network ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        {"d_model": 30, "n_heads": 4},
        {"latent": 0},
        {"dropout": 1.0},
        {"kl_weight": -1.0},
        {"ball_patch": 0},
        {"decoder_layers": 1.5},
    ],
)
def test_params_reject_bad_values(kwargs):
    with pytest.raises(ValueError):
        ACTParams(**kwargs)


@pytest.mark.parametrize("n_ball, patch", [(32, 4), (8, 3), (5, 8)])
def test_network_shapes_and_ball_patches(n_ball, patch):
    torch.manual_seed(0)
    net = ACTNet(n_ball, 18, ACTParams(**{**SMALL_NET, "ball_patch": patch})).eval()
    assert net.n_tokens == -(-n_ball // patch)
    ball, chair, target = torch.randn(3, n_ball, 2), torch.randn(3, 2), torch.randn(3, 18, 2)
    mu, logvar = net.posterior(ball, chair, target)
    assert mu.shape == logvar.shape == (3, 8)
    out = net.decode(ball, chair, mu)
    assert out.shape == (3, 18, 2) and torch.isfinite(out).all()
    # the latent reaches the plan: a different z gives a different chunk
    assert not torch.allclose(out, net.decode(ball, chair, mu + 1.0))


def test_posterior_ignores_masked_target_steps():
    torch.manual_seed(0)
    net = ACTNet(8, 6, ACTParams(**SMALL_NET)).eval()
    ball, chair, target = torch.randn(2, 8, 2), torch.randn(2, 2), torch.randn(2, 6, 2)
    mask = torch.ones(2, 6, dtype=torch.bool)
    mask[:, 4:] = False
    changed = target.clone()
    changed[:, 4:] += 5.0
    a = net.posterior(ball, chair, target, mask)
    b = net.posterior(ball, chair, changed, mask)
    torch.testing.assert_close(a, b)
    assert not torch.allclose(a[0], net.posterior(ball, chair, changed)[0])


def test_losses():
    pred, target = torch.zeros(2, 3, 2), torch.ones(2, 3, 2)
    mask = torch.tensor([[True, True, False], [True, False, False]])
    target[0, 2] = 100.0  # masked out
    assert float(masked_l1(pred, target, mask)) == pytest.approx(1.0)
    mu, logvar = torch.zeros(4, 8), torch.zeros(4, 8)
    assert float(kl_to_standard_normal(mu, logvar)) == 0.0
    assert float(kl_to_standard_normal(mu + 1.0, logvar)) == pytest.approx(4.0)  # 8 * 0.5


# --- learning ------------------------------------------------------------------------------------


def test_learns_where_the_chair_goes_better_than_a_constant(trained, test_windows):
    w = test_windows
    mean_plan = landing_windows(1000, 0).target.mean(0)
    constant = rmse(np.broadcast_to(mean_plan, w.target.shape), w.target)
    learnt = rmse(trained.plan(w.ball, w.chair), w.target)
    assert learnt < 0.4 * constant, (learnt, constant)


@pytest.mark.slow
def test_learns_the_full_size_window_with_default_params():
    config = WindowConfig("post", "image")
    policy = make_policy("act", config, seed=0, train=TrainConfig(steps=600, batch_size=64))
    policy.fit(landing_windows(2000, 0, config))
    w = landing_windows(300, 2, config)
    constant = rmse(np.broadcast_to(w.target.mean(0), w.target.shape), w.target)
    assert rmse(policy.plan(w.ball, w.chair), w.target) < 0.3 * constant


def test_plans_are_deterministic_with_z_zero(trained, test_windows):
    w = test_windows
    a = trained.plan(w.ball[:10], w.chair[:10], seed=1)
    np.testing.assert_array_equal(a, trained.plan(w.ball[:10], w.chair[:10], seed=2))
    # one window alone plans what it planned in the batch, up to float32 summation order
    np.testing.assert_allclose(a[3], trained.plan(w.ball[3], w.chair[3]), atol=1e-3)


def test_validation_loss_is_the_l1_of_the_z_zero_plan(trained, test_windows):
    batch = trained.batch(test_windows)
    trained.net.eval()
    with torch.no_grad():
        val = trained.loss(batch, torch.Generator().manual_seed(0))
        plan = trained.predict(batch.ball, batch.chair, torch.Generator())
    torch.testing.assert_close(val, masked_l1(plan, batch.target, batch.target_mask))
    trained.net.train()
    with torch.no_grad():
        train_loss = trained.loss(batch, torch.Generator().manual_seed(0))
    trained.net.eval()
    assert float(train_loss) != float(val)  # with the KL term and a sampled z


# --- files ---------------------------------------------------------------------------------------


def test_save_load_round_trip_gives_identical_plans(trained, test_windows, tmp_path):
    path = trained.save(tmp_path / "act")
    loaded = courtnav.policy.load(path)
    assert isinstance(loaded, ACTPolicy)
    w = test_windows
    np.testing.assert_array_equal(loaded.plan(w.ball, w.chair), trained.plan(w.ball, w.chair))
    params = json.loads((path / "policy.json").read_text())["config"]["params"]
    assert params["kl_weight"] == 10.0 and params["d_model"] == 32


# --- bad input -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "ball_shape, chair_shape",
    [((8, 3), (2,)), ((32, 2), (2,)), ((8, 2), (3,)), ((4, 8, 2), (4, 3))],
)
def test_bad_input_shapes_raise(trained, ball_shape, chair_shape):
    with pytest.raises(ValueError, match="ball|chair"):
        trained.plan(np.zeros(ball_shape), np.zeros(chair_shape))


# --- temporal ensembling ------------------------------------------------------------------------


def test_temporal_ensemble_of_one_chunk_is_that_chunk():
    chunk = np.arange(12.0).reshape(6, 2)
    np.testing.assert_array_equal(temporal_ensemble(chunk[None]), chunk)


def test_temporal_ensemble_aligns_chunks_by_time():
    # chunk k planned at step k predicts times k+1 .. k+T; a consistent planner's chunks
    # agree on every shared time, so their ensemble is the newest chunk itself
    horizon, k_count = 6, 4
    times = np.arange(k_count)[:, None] + np.arange(1, horizon + 1)[None, :]
    chunks = np.stack([times, -times], axis=-1).astype(float)
    for m in (0.0, 0.01, 1.0):
        np.testing.assert_allclose(temporal_ensemble(chunks, m), chunks[-1])


def test_temporal_ensemble_weights_the_oldest_most():
    horizon = 3
    old = np.zeros((horizon, 1))
    new = np.ones((horizon, 1))
    # time of new[0] is old[1]; with m the weights are 1 (old) and exp(-m) (new)
    out = temporal_ensemble(np.stack([old, new]), m=np.log(3.0))
    assert out[0, 0] == pytest.approx(0.25)  # (0 * 1 + 1 * 1/3) / (4/3)
    assert out[-1, 0] == 1.0  # only the newest chunk reaches that far
    assert temporal_ensemble(np.stack([old, new]), m=0.0)[0, 0] == pytest.approx(0.5)


def test_temporal_ensembler_keeps_the_last_horizon_chunks():
    ens = TemporalEnsembler(3, m=0.0)
    for k in range(5):
        out = ens.update(np.full((3, 2), float(k)))
    assert len(ens) == 3
    # newest chunk's step 0 is covered by chunks 2, 3, 4
    np.testing.assert_allclose(out[0], [3.0, 3.0])
    ens.reset()
    assert len(ens) == 0
    np.testing.assert_array_equal(ens.update(np.ones((3, 2))), np.ones((3, 2)))


@pytest.mark.parametrize(
    "chunks, m",
    [(np.zeros((3, 2)), 0.01), (np.zeros((0, 3, 2)), 0.01), (np.zeros((2, 3, 2)), -1.0)],
)
def test_temporal_ensemble_rejects_bad_input(chunks, m):
    with pytest.raises(ValueError):
        temporal_ensemble(chunks, m)


def test_temporal_ensembler_rejects_bad_chunks():
    ens = TemporalEnsembler(3)
    with pytest.raises(ValueError, match="chunk must"):
        ens.update(np.zeros((4, 2)))
    ens.update(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="previous"):
        ens.update(np.zeros((3, 3)))
    nan = np.zeros((2, 3, 2))
    nan[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        temporal_ensemble(nan)


@settings(max_examples=30, deadline=None)
@given(
    k_count=st.integers(1, 6),
    horizon=st.integers(1, 8),
    m=st.floats(0.0, 2.0),
    seed=st.integers(0, 1000),
)
def test_temporal_ensemble_stays_within_the_chunks_it_averages(k_count, horizon, m, seed):
    chunks = np.random.default_rng(seed).normal(size=(k_count, horizon, 2))
    out = temporal_ensemble(chunks, m)
    assert out.shape == (horizon, 2)
    assert (out <= chunks.max(axis=(0, 1)) + 1e-12).all()
    assert (out >= chunks.min(axis=(0, 1)) - 1e-12).all()
    np.testing.assert_allclose(out[-1], chunks[-1, -1])  # only the newest reaches its end
