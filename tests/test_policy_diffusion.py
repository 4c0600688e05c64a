"""The diffusion planner: U-Net, schedulers, EMA, the pinned start, learning, files, ONNX."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import courtnav.policy
from courtnav.data import default_canonical_camera
from courtnav.data.windows import WindowConfig, WindowSet
from courtnav.errors import UserError
from courtnav.geometry import apply_homography, invert_homography
from courtnav.policy import TrainConfig, make_policy
from courtnav.policy.diffusion import (
    DiffusionNet,
    DiffusionParams,
    DiffusionPolicy,
    check_plan_inputs,
    make_schedulers,
    sampler_alphas,
)
from courtnav.policy.export import OnnxPlanner, export_diffusion
from courtnav.policy.unet1d import ConditionalUnet1D, UNetConfig

SMALL_WINDOW = WindowConfig("post", "image", n_ball=8, n_chair=6)
SMALL_NET = {"down_dims": [16, 32]}


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    # Tiny networks gain nothing from threads, and on a busy machine they lose a lot to them.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def landing_windows(n: int, seed: int, config: WindowConfig = SMALL_WINDOW) -> WindowSet:
    """The chair drives towards where the ball will land (the post window's last point):
    ball on an arc from the far court, chair covering 60 % of the way over the chunk."""
    rng = np.random.default_rng(seed)
    start = rng.uniform([300, 150], [900, 250], (n, 2))
    land = rng.uniform([300, 450], [1000, 650], (n, 2))
    s = np.linspace(0.0, 1.0, config.n_ball)[None, :, None]
    ball = start[:, None] + (land - start)[:, None] * s
    ball[..., 1] -= 120.0 * np.sin(np.pi * s[..., 0])
    chair = rng.uniform([300, 550], [1000, 700], (n, 2))
    k = np.arange(1, config.n_chair + 1)[None, :, None] / config.n_chair
    goal = land
    if config.action == "task":
        H_inv = invert_homography(default_canonical_camera().H)
        chair_court = apply_homography(H_inv, chair)
        goal, chair_base = apply_homography(H_inv, land), chair_court
    else:
        chair_base = chair
    target = chair_base[:, None] + (goal - chair_base)[:, None] * 0.6 * k
    return WindowSet(
        config=config,
        ball=ball,
        ball_mask=np.ones((n, config.n_ball), bool),
        chair=chair,
        target=target,
        target_mask=np.ones((n, config.n_chair), bool),
        episode_id=np.array([f"s{seed}:{i // 10:04d}" for i in range(n)]),
        frame=np.arange(n) % 10,
        fps=25.0,
        canonical_P=default_canonical_camera().P,
    )


def rmse(plan: np.ndarray, truth: np.ndarray) -> float:
    return float(np.sqrt(((plan - truth) ** 2).sum(-1).mean()))


def quick_policy(config: WindowConfig = SMALL_WINDOW, steps: int = 2, **params) -> DiffusionPolicy:
    """A policy fitted for a couple of steps: a normaliser and weights, nothing learnt."""
    policy = make_policy(
        "diffusion",
        config,
        seed=3,
        train=TrainConfig(steps=steps, batch_size=32),
        **{**SMALL_NET, **params},
    )
    policy.fit(landing_windows(64, 5, config))
    return policy


@pytest.fixture(scope="module")
def trained() -> DiffusionPolicy:
    policy = make_policy(
        "diffusion",
        SMALL_WINDOW,
        seed=0,
        train=TrainConfig(steps=400, batch_size=64, lr=3e-3),
        **SMALL_NET,
    )
    policy.fit(landing_windows(1000, 0))
    return policy


@pytest.fixture(scope="module")
def test_windows() -> WindowSet:
    return landing_windows(200, 2)


# --- network ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        {"down_dims": ()},
        {"down_dims": (12, 32)},  # not a multiple of n_groups
        {"kernel_size": 4},
        {"step_embed_dim": 3},
        {"step_embed_dim": 2},
        {"cond_dim": 0},
    ],
)
def test_unet_config_rejects_bad_shapes(kwargs):
    with pytest.raises(ValueError):
        UNetConfig(**kwargs)


@pytest.mark.parametrize("down_dims, horizon", [((16,), 7), ((16, 32), 20), ((8, 16, 32), 24)])
def test_unet_predicts_noise_of_the_sample_shape(down_dims, horizon):
    torch.manual_seed(0)
    net = ConditionalUnet1D(UNetConfig(cond_dim=10, down_dims=down_dims))
    x = torch.randn(3, horizon, 2)
    out = net(x, torch.tensor([0, 5, 99]), torch.randn(3, 10))
    assert out.shape == x.shape and torch.isfinite(out).all()


def test_unet_rejects_a_horizon_it_cannot_halve_and_bad_samples():
    net = ConditionalUnet1D(UNetConfig(cond_dim=4, down_dims=(8, 16)))
    with pytest.raises(ValueError, match="multiple of 2"):
        net(torch.zeros(1, 19, 2), torch.zeros(1, dtype=torch.int64), torch.zeros(1, 4))
    with pytest.raises(ValueError, match="sample must be"):
        net(torch.zeros(1, 20, 3), torch.zeros(1, dtype=torch.int64), torch.zeros(1, 4))


def test_film_split_depends_on_step_and_condition():
    torch.manual_seed(0)
    net = ConditionalUnet1D(UNetConfig(cond_dim=4, down_dims=(8, 16))).eval()
    x, c = torch.randn(2, 8, 2), torch.randn(2, 4)
    with torch.no_grad():
        a = net(x, torch.tensor([3, 3]), c)
        b = net(x, torch.tensor([50, 50]), c)
        d = net(x, torch.tensor([3, 3]), c + 1.0)
        direct = net.trunk(x, net.step_film(torch.tensor([3, 3])) + net.cond_film(c))
    assert not torch.allclose(a, b) and not torch.allclose(a, d)
    torch.testing.assert_close(a, direct)


# --- params, schedulers, EMA -------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        {"beta_schedule": "cosine"},
        {"sampler": "euler"},
        {"num_inference_steps": 0},
        {"num_inference_steps": 200, "num_train_timesteps": 100},
        {"ema_max_decay": 1.0},
        {"down_dims": [12, 24]},
        {"down_dims": "wide"},
        {"kernel_size": True},
    ],
)
def test_params_reject_bad_values(kwargs):
    with pytest.raises(ValueError):
        DiffusionParams(**kwargs)


def test_default_schedule_is_cosine_ddpm_training_and_ten_ddim_steps():
    from diffusers import DDIMScheduler, DDPMScheduler

    train, sample = make_schedulers(DiffusionParams())
    assert isinstance(train, DDPMScheduler) and isinstance(sample, DDIMScheduler)
    assert train.config.beta_schedule == sample.config.beta_schedule == "squaredcos_cap_v2"
    assert len(sample.timesteps) == 10
    timesteps, alpha, alpha_prev = sampler_alphas(sample)
    assert timesteps[0] > timesteps[-1] == 0
    # noise falls as sampling proceeds, to clean data after the last step
    assert np.all(np.diff(alpha) > 0) and alpha_prev[-1] == 1.0
    np.testing.assert_allclose(alpha_prev[:-1], alpha[1:])


def test_ema_starts_as_a_copy_then_lags_behind():
    torch.manual_seed(0)
    net = DiffusionNet(UNetConfig(cond_dim=4, down_dims=(8, 16)), ema=True)
    with torch.no_grad():
        for p in net.model.parameters():
            p.add_(1.0)
    assert net.update_ema(0.75, 0.9999) == 0.0  # first update: a copy
    for avg, cur in zip(net.ema.parameters(), net.model.parameters(), strict=True):
        torch.testing.assert_close(avg, cur)
    decays = []
    for _ in range(5):
        with torch.no_grad():
            for p in net.model.parameters():
                p.add_(1.0)
        decays.append(net.update_ema(0.75, 0.9999))
    assert all(0 < a < b < 1 for a, b in zip(decays, decays[1:], strict=False))
    cur = next(net.model.parameters())
    avg = next(net.ema.parameters())
    assert (avg < cur).all()  # behind the live weights, which kept rising
    assert int(net.ema_updates) == 6 and "ema_updates" in net.state_dict()


def test_ema_off_samples_from_the_live_weights():
    net = DiffusionNet(UNetConfig(cond_dim=4, down_dims=(8, 16)), ema=False)
    assert net.ema is None and net.sampling_model is net.model
    assert not any(k.startswith("ema.") for k in net.state_dict())


# --- the pinned start ----------------------------------------------------------------------------


@pytest.mark.parametrize("action", ["image", "task"])
def test_start_is_the_chair_exactly_for_every_sample(action):
    config = WindowConfig("post", action, n_ball=8, n_chair=6)
    policy = quick_policy(config)
    w = landing_windows(16, 9, config)
    traj = policy.trajectory(w.ball, w.chair, seed=4)
    assert traj.shape == (16, 7, 2)
    expected = w.chair
    if action == "task":
        expected = apply_homography(invert_homography(default_canonical_camera().H), w.chair)
    assert np.array_equal(traj[:, 0], expected)
    samples = policy.plan_samples(w.ball[0], w.chair[0], 12, seed=1)
    assert samples.shape == (12, 6, 2)
    # plans are the waypoints after the start: plan == trajectory[1:] for the same seed
    np.testing.assert_array_equal(policy.plan(w.ball, w.chair, seed=4), traj[:, 1:])


def test_start_is_pinned_in_the_normalised_sequence_at_the_end_of_denoising():
    policy = quick_policy()
    w = landing_windows(8, 9)
    n = policy.normalizer
    ball = torch.as_tensor(n.ball.transform(w.ball), dtype=torch.float32)
    chair = torch.as_tensor(n.chair.transform(w.chair), dtype=torch.float32)
    noise = torch.randn(8, policy.horizon, 2, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        x = policy.denoise(ball, chair, noise)
    assert torch.equal(x[:, 0], policy.start(chair))


def test_trained_plans_start_next_to_the_chair(trained, test_windows):
    # the pin shapes the rest of the plan: its first waypoint is one step away from the
    # chair, far closer than the plans' spread over the image
    w = test_windows
    plans = trained.plan(w.ball, w.chair)
    first_step = np.linalg.norm(plans[:, 0] - w.chair, axis=1)
    true_step = np.linalg.norm(w.target[:, 0] - w.chair, axis=1)
    assert np.median(first_step) < 3 * np.median(true_step) + 5.0


# --- learning ------------------------------------------------------------------------------------


def test_learns_where_the_chair_goes_better_than_a_constant(trained, test_windows):
    w = test_windows
    constant = rmse(
        np.broadcast_to(landing_windows(1000, 0).target.mean(0), w.target.shape), w.target
    )
    learnt = rmse(trained.plan(w.ball, w.chair), w.target)
    assert learnt < 0.6 * constant, (learnt, constant)
    log = trained.train_log
    assert log.steps == 400 and log.history[-1]["train_loss"] < log.history[0]["train_loss"]


@pytest.mark.slow
def test_learns_the_full_size_window_with_default_params():
    config = WindowConfig("post", "image")
    policy = make_policy(
        "diffusion", config, seed=0, train=TrainConfig(steps=1500, batch_size=128, lr=2e-3)
    )
    policy.fit(landing_windows(3000, 0, config))
    w = landing_windows(300, 2, config)
    constant = rmse(np.broadcast_to(w.target.mean(0), w.target.shape), w.target)
    assert rmse(policy.plan(w.ball, w.chair), w.target) < 0.3 * constant


def test_training_is_reproducible_per_seed():
    a, b = quick_policy(steps=3), quick_policy(steps=3)
    for (ka, va), (kb, vb) in zip(
        a.net.state_dict().items(), b.net.state_dict().items(), strict=True
    ):
        assert ka == kb and torch.equal(va, vb)
    w = landing_windows(4, 9)
    np.testing.assert_array_equal(a.plan(w.ball, w.chair), b.plan(w.ball, w.chair))
    assert not np.array_equal(a.plan(w.ball, w.chair, seed=1), a.plan(w.ball, w.chair, seed=2))


def test_masked_loss_and_ddpm_sampler_run():
    policy = quick_policy(masked=True, sampler="ddpm", num_inference_steps=5)
    w = landing_windows(4, 9)
    plans = policy.plan(w.ball, w.chair)
    assert plans.shape == (4, 6, 2) and np.isfinite(plans).all()
    with pytest.raises(ValueError, match="ddim"):
        export_diffusion(policy)


# --- files ---------------------------------------------------------------------------------------


def test_save_load_round_trip_gives_identical_plans(trained, test_windows, tmp_path):
    path = trained.save(tmp_path / "model")
    loaded = courtnav.policy.load(path)
    assert isinstance(loaded, DiffusionPolicy)
    w = test_windows
    for seed in (None, 7):
        np.testing.assert_array_equal(
            loaded.plan(w.ball, w.chair, seed=seed), trained.plan(w.ball, w.chair, seed=seed)
        )
    assert int(loaded.net.ema_updates) == 400


def test_saved_config_holds_the_schedule(trained, tmp_path):
    path = trained.save(tmp_path / "model")
    params = json.loads((path / "policy.json").read_text())["config"]["params"]
    assert params["beta_schedule"] == "squaredcos_cap_v2"
    assert params["sampler"] == "ddim" and params["num_inference_steps"] == 10
    assert params["num_train_timesteps"] == 100 and params["down_dims"] == [16, 32]
    loaded = courtnav.policy.load(path)
    assert loaded.sample_scheduler.config.beta_schedule == "squaredcos_cap_v2"
    assert len(loaded.sample_scheduler.timesteps) == 10


def test_load_rejects_weights_of_another_shape(trained, tmp_path):
    path = trained.save(tmp_path / "model")
    meta = json.loads((path / "policy.json").read_text())
    meta["config"]["params"]["down_dims"] = [16, 48]
    (path / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(UserError, match="does not fit"):
        courtnav.policy.load(path)


# --- ONNX ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def onnx_planner(trained) -> OnnxPlanner:
    return export_diffusion(trained)


@pytest.mark.parametrize("batch", [1, 37])
def test_onnx_planner_equals_pytorch(trained, onnx_planner, test_windows, batch):
    w = test_windows
    noise = np.random.default_rng(batch).standard_normal((batch, trained.horizon, 2))
    ours = onnx_planner.trajectory(w.ball[:batch], w.chair[:batch], noise=noise)
    theirs = trained.trajectory(w.ball[:batch], w.chair[:batch], noise=noise)
    t = trained.normalizer.target
    np.testing.assert_allclose(t.transform(ours), t.transform(theirs), atol=1e-4, rtol=0)
    assert np.array_equal(ours[:, 0], w.chair[:batch])


def test_onnx_planner_save_load_and_seeded_plans(onnx_planner, test_windows, tmp_path):
    w = test_windows
    loaded = OnnxPlanner.load(onnx_planner.save(tmp_path / "onnx"))
    a = onnx_planner.plan(w.ball[:5], w.chair[:5], seed=3)
    np.testing.assert_array_equal(loaded.plan(w.ball[:5], w.chair[:5], seed=3), a)
    assert loaded.plan(w.ball[0], w.chair[0]).shape == (6, 2)
    assert not np.array_equal(a, onnx_planner.plan(w.ball[:5], w.chair[:5], seed=4))
    (tmp_path / "onnx" / "planner.json").write_text("{}")
    with pytest.raises(UserError):
        OnnxPlanner.load(tmp_path / "onnx")


@pytest.mark.slow
def test_dynamo_export_equals_pytorch(trained, test_windows):
    w = test_windows
    noise = np.random.default_rng(0).standard_normal((3, trained.horizon, 2))
    ours = export_diffusion(trained, dynamo=True).trajectory(w.ball[:3], w.chair[:3], noise=noise)
    np.testing.assert_allclose(
        ours, trained.trajectory(w.ball[:3], w.chair[:3], noise=noise), atol=1e-2
    )


# --- bad input -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "ball_shape, chair_shape",
    [((8, 3), (2,)), ((7, 2), (2,)), ((8, 2), (1, 2)), ((4, 8, 2), (3, 2)), ((8,), (2,))],
)
def test_bad_input_shapes_raise(trained, onnx_planner, ball_shape, chair_shape):
    ball, chair = np.zeros(ball_shape), np.zeros(chair_shape)
    for plan in (trained.plan, trained.trajectory, onnx_planner.plan):
        with pytest.raises(ValueError, match="ball|chair"):
            plan(ball, chair)


def test_nan_input_noise_shape_and_batched_samples_raise(trained, onnx_planner, test_windows):
    w = test_windows
    ball = w.ball[0].copy()
    ball[3, 1] = np.nan
    for plan in (trained.plan, onnx_planner.plan):
        with pytest.raises(ValueError, match="ball holds NaN"):
            plan(ball, w.chair[0])
    for planner in (trained, onnx_planner):
        with pytest.raises(ValueError, match="noise"):
            planner.trajectory(w.ball[:2], w.chair[:2], noise=np.zeros((2, 3, 2)))
    with pytest.raises(ValueError, match="one window"):
        trained.plan_samples(w.ball[:2], w.chair[:2], 4)
    with pytest.raises(ValueError, match="n must be"):
        trained.plan_samples(w.ball[0], w.chair[0], 0)


def test_untrained_policy_refuses_to_plan():
    policy = make_policy("diffusion", SMALL_WINDOW, **SMALL_NET)
    with pytest.raises(ValueError, match="not trained"):
        policy.trajectory(np.zeros((8, 2)), np.zeros(2))
    with pytest.raises(ValueError, match="not trained"):
        export_diffusion(policy)


@settings(max_examples=25, deadline=None)
@given(
    batch=st.integers(1, 5),
    single=st.booleans(),
    scale=st.floats(1.0, 2000.0),
)
def test_check_plan_inputs_round_trips_shapes(batch, single, scale):
    rng = np.random.default_rng(batch)
    ball = rng.uniform(0, scale, (8, 2) if single else (batch, 8, 2))
    chair = rng.uniform(0, scale, (2,) if single else (batch, 2))
    b, c, was_single = check_plan_inputs(ball, chair, 8)
    assert was_single == single
    assert b.shape == (1 if single else batch, 8, 2) and c.shape == (len(b), 2)
    np.testing.assert_array_equal(b.reshape(ball.shape), ball)
