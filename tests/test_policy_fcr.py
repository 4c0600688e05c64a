"""The policy interface, the shared training loop, and the FCR and AE+FCR baselines."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import courtnav.policy
from courtnav.data import default_canonical_camera
from courtnav.data.windows import WindowConfig, WindowSet
from courtnav.errors import UserError
from courtnav.policy import (
    Batch,
    Policy,
    PolicyConfig,
    TrainConfig,
    make_policy,
    policy_class,
    run_training,
)
from courtnav.policy import base as policy_base
from courtnav.policy.ae_fcr import AEFCRPolicy
from courtnav.policy.fcr import FCRPolicy

OWN_KINDS = ["fcr", "ae_fcr"]
SMALL = {
    "fcr": {"hidden": [64, 64]},
    "ae_fcr": {"encoder": [64], "latent": 8, "hidden": [64, 64]},
}


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    # Tiny networks gain nothing from threads, and on a busy machine they lose a lot to them.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def landing_windows(n: int, seed: int, config: WindowConfig | None = None) -> WindowSet:
    """The chair drives towards where the ball lands: the post window's last ball point.
    Ten windows per episode, ball on an arc, chair covering 60 % of the way in 18 steps."""
    cfg = config or WindowConfig("post", "image")
    rng = np.random.default_rng(seed)
    start = rng.uniform([300, 150], [900, 250], (n, 2))
    land = rng.uniform([300, 450], [1000, 650], (n, 2))
    s = np.linspace(0.0, 1.0, cfg.n_ball)[None, :, None]
    ball = start[:, None] + (land - start)[:, None] * s
    ball[..., 1] -= 120.0 * np.sin(np.pi * s[..., 0])
    chair = rng.uniform([300, 550], [1000, 700], (n, 2))
    k = np.arange(1, cfg.n_chair + 1)[None, :, None] / cfg.n_chair
    target = chair[:, None] + (land - chair)[:, None] * 0.6 * k
    return WindowSet(
        config=cfg,
        ball=ball,
        ball_mask=np.ones((n, cfg.n_ball), bool),
        chair=chair,
        target=target,
        target_mask=np.ones((n, cfg.n_chair), bool),
        episode_id=np.array([f"s{seed}:{i // 10:04d}" for i in range(n)]),
        frame=np.arange(n) % 10,
        fps=25.0,
        canonical_P=default_canonical_camera().P,
    )


def small_policy(kind: str, seed: int = 0, **train) -> Policy:
    budget = {"steps": 300, "batch_size": 64, "lr": 3e-3, "eval_every": 100, **train}
    return make_policy(kind, seed=seed, train=TrainConfig(**budget), **SMALL[kind])


@pytest.fixture(scope="module")
def data():
    return landing_windows(1200, 0), landing_windows(200, 1)


@pytest.fixture(scope="module")
def trained(data):
    train, val = data
    out = {}
    for kind in OWN_KINDS:
        policy = small_policy(kind)
        policy.fit(train, val)
        out[kind] = policy
    return out


# --- learning --------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", OWN_KINDS)
def test_learns_to_drive_towards_the_landing_point(trained, data, kind):
    _, val = data
    policy = trained[kind]
    plans = policy.plan(val.ball, val.chair)
    assert plans.shape == (len(val), 18, 2)
    error = np.linalg.norm(plans - val.target, axis=2).mean()
    stay = np.linalg.norm(val.chair[:, None] - val.target, axis=2).mean()  # not moving at all
    assert error < 0.1 * stay, (error, stay)
    assert error < 15.0  # pixels, over targets spanning about 700
    log = policy.train_log
    assert log.steps == 300 and not log.stopped_early
    assert [h["step"] for h in log.history] == [100, 200, 300]
    assert log.history[-1]["val_loss"] < log.history[0]["val_loss"]


@pytest.mark.parametrize("kind", OWN_KINDS)
def test_single_and_batched_plans_agree(trained, data, kind):
    _, val = data
    policy = trained[kind]
    batched = policy.plan(val.ball[:5], val.chair[:5])
    single = policy.plan(val.ball[3], val.chair[3])
    assert single.shape == (18, 2)
    np.testing.assert_allclose(single, batched[3], rtol=1e-6, atol=1e-4)
    assert policy.plan(val.ball[:0], val.chair[:0]).shape == (0, 18, 2)


def test_task_action_plans_in_metres():
    cfg = WindowConfig("pre", "task")
    train = landing_windows(300, 0, cfg)
    # Court-metre targets: a rescaled copy of the pixel mapping.
    metres = WindowSet(**{**train.__dict__, "target": train.target / 100.0})
    policy = make_policy("fcr", cfg, train=TrainConfig(steps=50, batch_size=64), hidden=[32])
    policy.fit(metres)
    assert policy.train_log.history[-1]["val_loss"] is None  # no validation split given
    plan = policy.plan(metres.ball[0], metres.chair[0])
    assert np.abs(plan).max() < 20.0  # metres, not pixels
    np.testing.assert_allclose(policy.normalizer.target.high, metres.target.reshape(-1, 2).max(0))


# --- files -----------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", OWN_KINDS)
def test_save_load_round_trip_gives_identical_plans(trained, data, kind, tmp_path):
    _, val = data
    policy = trained[kind]
    policy.info = {"note": "round trip"}
    path = policy.save(tmp_path / "model")
    assert sorted(p.name for p in path.iterdir()) == ["model.safetensors", "policy.json"]
    meta = json.loads((path / "policy.json").read_text())
    assert meta["kind"] == kind and meta["format"] == "courtnav-policy"
    assert meta["config"]["window"] == {
        "condition": "post",
        "action": "image",
        "n_ball": 32,
        "n_chair": 18,
    }
    assert meta["config"]["params"]["hidden"] == SMALL[kind]["hidden"]
    for loaded in (
        courtnav.policy.load(path),
        Policy.load(path / "policy.json"),
        type(policy).load(path / "model.safetensors"),
    ):
        assert type(loaded) is type(policy)
        np.testing.assert_array_equal(
            loaded.plan(val.ball, val.chair), policy.plan(val.ball, val.chair)
        )
        assert loaded.config == policy.config and loaded.fps == 25.0
        assert loaded.info == {"note": "round trip"}
        np.testing.assert_array_equal(loaded.canonical_P, default_canonical_camera().P)
        assert loaded.train_log.history == policy.train_log.history
    other = AEFCRPolicy if kind == "fcr" else FCRPolicy
    with pytest.raises(UserError, match="not"):
        other.load(path)


def test_load_errors_name_the_file(trained, tmp_path):
    with pytest.raises(UserError, match="no such model"):
        courtnav.policy.load(tmp_path / "absent")
    path = trained["fcr"].save(tmp_path / "m")
    config = path / "policy.json"
    good = config.read_text()

    config.write_text("{not json")
    with pytest.raises(UserError, match="not valid JSON"):
        courtnav.policy.load(path)
    config.write_text(json.dumps({**json.loads(good), "format": "pickle"}))
    with pytest.raises(UserError, match="not a courtnav policy"):
        courtnav.policy.load(path)
    config.write_text(json.dumps({**json.loads(good), "format_version": 99}))
    with pytest.raises(UserError, match="version"):
        courtnav.policy.load(path)
    meta = json.loads(good)
    meta["config"]["params"]["hidden"] = [65, 64]  # weights no longer fit
    config.write_text(json.dumps(meta))
    with pytest.raises(UserError, match="does not fit"):
        courtnav.policy.load(path)
    config.write_text(good)
    (path / "model.safetensors").write_bytes(b"garbage")
    with pytest.raises(UserError, match="model.safetensors"):
        courtnav.policy.load(path)


def test_untrained_policy_cannot_plan_or_save(tmp_path):
    policy = make_policy("fcr", hidden=[8])
    with pytest.raises(ValueError, match="not trained"):
        policy.plan(np.zeros((32, 2)), np.zeros(2))
    with pytest.raises(ValueError, match="not trained"):
        policy.save(tmp_path / "m")


# --- inputs ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("ball", "chair", "match"),
    [
        (np.zeros((31, 2)), np.zeros(2), "ball"),
        (np.zeros((32, 3)), np.zeros(2), "ball"),
        (np.zeros((32, 2)), np.zeros(3), "chair"),
        (np.zeros((32, 2)), np.zeros((1, 2)), "chair"),
        (np.zeros((4, 32, 2)), np.zeros((3, 2)), "chair"),
        (np.zeros((4, 32, 2)), np.zeros(2), "chair"),
        (np.zeros((2, 4, 32, 2)), np.zeros((4, 2)), "ball"),
        (np.full((32, 2), np.nan), np.zeros(2), "NaN"),
        (np.zeros((32, 2)), np.array([np.inf, 0.0]), "chair"),
    ],
)
def test_bad_plan_inputs_raise(trained, ball, chair, match):
    with pytest.raises(ValueError, match=match):
        trained["fcr"].plan(ball, chair)


def test_fit_rejects_windows_of_another_config(data):
    train, _ = data
    policy = make_policy("fcr", WindowConfig("pre", "image"), hidden=[8])
    with pytest.raises(ValueError, match="plans from"):
        policy.fit(train)


@pytest.mark.parametrize(
    ("kind", "params"),
    [
        ("fcr", {"hidden": []}),
        ("fcr", {"hidden": [0]}),
        ("fcr", {"activation": "tanhh"}),
        ("fcr", {"depth": 3}),
        ("ae_fcr", {"latent": 0}),
        ("ae_fcr", {"recon_weight": -1.0}),
    ],
)
def test_bad_params_raise(kind, params):
    with pytest.raises(ValueError):
        make_policy(kind, **params)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"steps": 10, "epochs": 2},
        {"steps": 0},
        {"lr": -1.0},
        {"batch_size": 0},
        {"schedule": "linear"},
        {"patience": 0},
        {"device": "nonsense"},
    ],
)
def test_bad_train_config_raises(kwargs):
    with pytest.raises(ValueError):
        TrainConfig(**kwargs)


def test_policy_config_round_trip():
    cfg = PolicyConfig(
        "ae_fcr", WindowConfig("pre", "task"), 7, TrainConfig(epochs=3), {"latent": 4}
    )
    assert PolicyConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    with pytest.raises(ValueError, match="kind"):
        PolicyConfig("mlp")


# --- registry --------------------------------------------------------------------------------


def test_registry_finds_kinds_and_explains_missing_ones(monkeypatch):
    assert policy_class("fcr") is FCRPolicy and policy_class("ae_fcr") is AEFCRPolicy
    with pytest.raises(ValueError, match="one of"):
        policy_class("teb")
    monkeypatch.delitem(policy_base._REGISTRY, "act", raising=False)
    monkeypatch.setitem(policy_base._MODULES, "act", "courtnav.policy._not_written_yet")
    with pytest.raises(UserError, match="'act' is not available.*_not_written_yet"):
        policy_class("act")
    with pytest.raises(UserError, match="not available"):
        make_policy("act")


# --- the training loop -----------------------------------------------------------------------


def scalar_problem(n: int, value: float) -> Batch:
    z = torch.zeros(n, 1, 2)
    return Batch(
        z,
        torch.ones(n, 1, dtype=bool),
        torch.zeros(n, 2),
        torch.full((n, 1, 2), value),
        torch.ones(n, 1, dtype=bool),
    )


def test_early_stopping_restores_the_best_weights():
    # One weight starts at -1 and is pulled to +1 by the training targets, while validation
    # wants 0: the validation loss falls, then rises, and training must stop near 0.
    w = torch.nn.Linear(1, 1, bias=False)
    with torch.no_grad():
        w.weight.fill_(-1.0)

    def loss(batch: Batch, generator: torch.Generator) -> torch.Tensor:
        return (w.weight[0, 0] - batch.target[:, 0, 0]).square().mean()

    config = TrainConfig(
        steps=500,
        batch_size=8,
        lr=0.02,
        weight_decay=0.0,
        patience=3,
        eval_every=5,
        max_grad_norm=None,
    )
    seen = []
    log = run_training(
        w, loss, scalar_problem(16, 1.0), scalar_problem(8, 0.0), config, 0, progress=seen.append
    )
    assert log.stopped_early and log.steps < 500
    assert log.steps == log.best_step + 3 * 5
    assert abs(float(w.weight.detach())) == pytest.approx(np.sqrt(log.best_val_loss), rel=1e-5)
    assert abs(float(w.weight.detach())) < 0.1
    assert [p.step for p in seen] == list(range(1, log.steps + 1))
    assert all((p.val_loss is not None) == (p.step >= 5) for p in seen)
    assert [p.evaluated for p in seen[:10]] == [False] * 4 + [True] + [False] * 4 + [True]


def test_fixed_budget_runs_to_the_end_in_steps_or_epochs():
    w = torch.nn.Linear(1, 1, bias=False)

    def loss(batch: Batch, generator: torch.Generator) -> torch.Tensor:
        return (w.weight[0, 0] - batch.target[:, 0, 0]).square().mean()

    train, val = scalar_problem(50, 1.0), scalar_problem(8, 0.0)
    log = run_training(w, loss, train, val, TrainConfig(epochs=3, batch_size=16), 0)
    assert log.steps == log.total_steps == 3 * 4 and not log.stopped_early
    assert len(log.history) == 3 and log.history[-1]["epoch"] == 3.0
    log = run_training(w, loss, train, None, TrainConfig(steps=7, batch_size=16), 0)
    assert log.steps == 7 and log.best_val_loss is None


def test_training_is_reproducible_from_the_seed(data):
    train, val = data
    plans = []
    for seed in (3, 3, 4):
        policy = small_policy("fcr", seed=seed, steps=30)
        policy.fit(train, val)
        plans.append(policy.plan(val.ball[:20], val.chair[:20]))
    np.testing.assert_array_equal(plans[0], plans[1])
    assert not np.allclose(plans[0], plans[2])
