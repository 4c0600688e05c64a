"""`courtnav train`: windows, split, training, checkpoint and summary, through Typer."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import typer
from safetensors.torch import load_file
from typer.testing import CliRunner

import courtnav.policy
from courtnav.cli.train import train
from courtnav.errors import UserError
from courtnav.policy import base as policy_base
from courtnav.policy.ae_fcr import AEFCRPolicy
from courtnav.policy.fcr import FCRPolicy
from test_data_windows import build_dataset

app = typer.Typer()
app.command()(train)
runner = CliRunner()
N_EPISODES = 10


def episode(k: int, j: np.ndarray):
    """Episode k: the ball flies from the far side to a landing pixel, and the chair drives
    towards it (pixels), with court metres a scaled copy."""
    rng = np.random.default_rng(k)
    start, land = rng.uniform([400, 150], [880, 250]), rng.uniform([300, 450], [1000, 650])
    s = (j / j[-1])[:, None]
    ball = start + (land - start) * s
    ball[:, 1] -= 150.0 * np.sin(np.pi * s[:, 0])
    chair0 = rng.uniform([300, 580], [1000, 700])
    chair = chair0 + (land - chair0) * 0.7 * s
    court = np.column_stack([(chair[:, 0] - 640.0) / 60.0, -12.0 + (700.0 - chair[:, 1]) / 40.0])
    return ball, chair, court


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("cli_train") / "ds"
    lengths = tuple(30 + 2 * k for k in range(N_EPISODES))
    return build_dataset(root, lengths=lengths, fn=episode)


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def run_json(*args) -> dict:
    res = invoke(*args, "--json")
    assert res.exit_code == 0, (res.output, res.exception)
    return json.loads(res.stdout)


def test_train_fcr_writes_a_loadable_model_and_a_summary(dataset, tmp_path):
    out = tmp_path / "fcr"
    summary = run_json(dataset, "--out", out, "--policy", "fcr", "--steps", "40", "--seed", "1")
    assert summary["policy"] == "fcr" and summary["condition"] == "post"
    assert summary["action"] == "image" and summary["mode"] == "automatic"
    assert summary["steps"] == summary["total_steps"] == 40
    assert summary["episodes"] == {"train": 7, "val": 2, "test": 1}
    assert sum(summary["windows"].values()) == sum(29 + 2 * k for k in range(N_EPISODES))
    assert summary["final_val_loss"] is not None and summary["best_val_loss"] is not None
    metrics = summary["test_metrics"]
    assert set(metrics) == {"rmse", "dtw", "icp", "jerk"}
    assert all(np.isfinite(v) and v >= 0 for v in metrics.values())

    assert sorted(p.name for p in out.iterdir()) == ["model.safetensors", "policy.json"]
    policy = courtnav.policy.load(out)
    assert isinstance(policy, FCRPolicy) and policy.config.seed == 1
    split = policy.info["split"]
    assert not set(split["train"]) & (set(split["val"]) | set(split["test"]))
    assert len(split["train"] + split["val"] + split["test"]) == N_EPISODES
    assert policy.info["test_metrics"] == metrics
    plan = policy.plan(np.zeros((32, 2)) + 600.0, np.array([640.0, 650.0]))
    assert plan.shape == (18, 2)


def test_same_seed_same_model_and_another_seed_another(dataset, tmp_path):
    args = ("--policy", "ae_fcr", "--steps", "25", "--batch-size", "64")
    for name, seed in (("a", 5), ("b", 5), ("c", 6)):
        run_json(dataset, "--out", tmp_path / name, *args, "--seed", seed)
    # Compare tensors, not bytes: safetensors orders its header metadata arbitrarily.
    weights = {n: load_file(tmp_path / n / "model.safetensors") for n in "abc"}
    assert weights["a"].keys() == weights["c"].keys()
    assert all(torch.equal(v, weights["b"][k]) for k, v in weights["a"].items())
    assert not all(torch.equal(v, weights["c"][k]) for k, v in weights["a"].items())
    ball, chair = np.linspace([500.0, 200.0], [700.0, 500.0], 32), np.array([640.0, 650.0])
    plans = {n: courtnav.policy.load(tmp_path / n).plan(ball, chair) for n in "abc"}
    np.testing.assert_array_equal(plans["a"], plans["b"])
    assert isinstance(courtnav.policy.load(tmp_path / "a"), AEFCRPolicy)


def test_task_space_pre_condition_with_epochs_and_early_stopping(dataset, tmp_path):
    out = tmp_path / "task"
    summary = run_json(
        dataset,
        "--out",
        out,
        "--policy",
        "fcr",
        "--condition",
        "pre",
        "--action",
        "task",
        "--epochs",
        "30",
        "--patience",
        "2",
        "--eval-every",
        "1",
        "--lr",
        "0.05",
    )
    policy = courtnav.policy.load(out)
    assert policy.window.condition == "pre" and policy.window.action == "task"
    # A learning rate this high overshoots within a few steps, so validation stops it.
    assert summary["stopped_early"] and summary["steps"] < summary["total_steps"]
    assert summary["steps"] == summary["best_step"] + 2
    assert policy.normalizer.target.high.max() < 30.0  # court metres, not pixels


def test_progress_and_validation_loss_are_shown(dataset, tmp_path):
    res = invoke(dataset, "--out", tmp_path / "m", "--policy", "fcr", "--steps", "10")
    assert res.exit_code == 0, res.output
    assert "training fcr (post, image)" in res.output
    assert "val loss" in res.output and "test: RMSE" in res.output
    assert f"saved {tmp_path / 'm'}" in res.output


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("--policy", "teb"), "--policy must be one of"),
        (("--policy", "fcr", "--condition", "during"), "--condition"),
        (("--policy", "fcr", "--action", "world"), "--action"),
        (("--policy", "fcr", "--mode", "manual"), "--mode"),
        (("--policy", "fcr", "--steps", "5", "--epochs", "2"), "--steps or --epochs"),
        (("--policy", "fcr", "--val", "0.6", "--test", "0.6"), "--val and --test"),
        (("--policy", "fcr", "--lr", "-1"), "lr"),
    ],
)
def test_bad_options_are_user_errors(dataset, tmp_path, args, match):
    res = invoke(dataset, "--out", tmp_path / "m", *args)
    assert isinstance(res.exception, UserError), res.output
    assert match in str(res.exception)
    assert not (tmp_path / "m").exists()


@pytest.mark.parametrize("kind", ["diffusion", "act"])
def test_a_kind_whose_module_does_not_import_is_a_clear_error(dataset, tmp_path, monkeypatch, kind):
    monkeypatch.delitem(policy_base._REGISTRY, kind, raising=False)
    monkeypatch.setitem(policy_base._MODULES, kind, f"courtnav.policy._no_{kind}_here")
    res = invoke(dataset, "--out", tmp_path / "m", "--policy", kind, "--steps", "5")
    assert isinstance(res.exception, UserError), res.output
    assert f"policy kind '{kind}' is not available" in str(res.exception)


def test_missing_dataset_names_the_file(tmp_path):
    res = invoke(tmp_path / "nowhere", "--out", tmp_path / "m", "--policy", "fcr")
    assert isinstance(res.exception, UserError)
    assert "nowhere" in str(res.exception)


def test_help_lists_every_policy_kind():
    """The help text names the kinds without importing torch; it must not drift from the
    registry."""
    from courtnav.cli.train import KIND_NAMES

    assert KIND_NAMES == courtnav.policy.KINDS
    res = runner.invoke(app, ["--help"])
    assert res.exit_code == 0
    for kind in courtnav.policy.KINDS:
        assert kind in res.output


def test_courtnav_help_does_not_import_torch_or_sklearn():
    """`courtnav --help` stays quick: the heavy stages load only when a command runs."""
    import subprocess
    import sys

    code = (
        "import sys, courtnav.cli.main as m; print(sorted({'torch', 'sklearn'} & set(sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
