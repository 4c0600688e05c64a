"""`courtnav benchmark imitation`: Table I rows trained and tested on one split per seed."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from courtnav.cli.main import app
from courtnav.data import update_review
from courtnav.eval.imitation import (
    TABLE_I,
    Row,
    flattening_step,
    history_frame,
    run_table,
    runs_frame,
    summarise,
    to_markdown,
)
from courtnav.policy.train import TrainConfig
from test_cli_train import N_EPISODES, episode
from test_data_windows import build_dataset

ROWS = (Row("FCR", "fcr", "post", "image"), Row("AE+FCR", "ae_fcr", "pre", "image"))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    torch.set_num_threads(1)
    root = build_dataset(
        tmp_path_factory.mktemp("imit") / "ds", lengths=(60,) * N_EPISODES, fn=episode
    )
    update_review(root, [f"v:{k:04d}" for k in range(N_EPISODES)], reject=["v:0003"])
    return root


def test_table_rows_cover_both_modes_and_seeds(dataset):
    results = run_table(dataset, seeds=[0, 1], train=TrainConfig(steps=30), rows=ROWS)
    assert len(results) == len(ROWS) * 2 * 2
    for r in results:
        assert set(r.metrics) == {"rmse", "dtw", "icp", "jerk"}
        assert all(np.isfinite(v) and v >= 0 for v in r.metrics.values())
        assert r.plans_m.shape == r.truth_m.shape and r.plans_m.shape[1:] == (18, 2)
    # Same test windows for every row and mode of a seed: the truth is identical.
    seed0 = [r for r in results if r.seed == 0]
    for r in seed0[1:]:
        if r.row.condition == seed0[0].row.condition:
            np.testing.assert_array_equal(r.truth_m, seed0[0].truth_m)
    summary = summarise(results)
    assert len(summary) == len(ROWS) * 2 and (summary["seeds"] == 2).all()
    table = to_markdown(summary)
    assert "FCR Post 2D I_space" in table and "±" in table
    # Every run keeps its training log: one runs row each, one history row per evaluation.
    runs = runs_frame(results)
    assert len(runs) == len(results) and (runs["steps"] == 30).all()
    assert (runs["flat_step"] <= 30).all() and (runs["best_step"] <= 30).all()
    history = history_frame(results)
    assert len(history) == sum(len(r.log.history) for r in results)
    assert history["val_loss"].notna().all()


def test_table_i_has_the_papers_rows():
    names = [r.name for r in TABLE_I]
    assert names[0] == "Diffusion Pre 2D I_space" and names[-1] == "Diffusion Post 2D T_space"
    assert len(names) == 8 and len(set(names)) == 8


def test_cli_writes_table_and_figure(dataset, tmp_path):
    out = tmp_path / "t"
    res = CliRunner().invoke(
        app,
        [
            "benchmark",
            "imitation",
            str(dataset),
            "--out",
            str(out),
            "--seeds",
            "1",
            "--steps",
            "20",
            "--rows",
            "fcr",
            "--threads",
            "1",
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    payload = json.loads(res.stdout.strip().splitlines()[-1])
    assert len(payload["rows"]) == 4  # FCR pre and post, semi and automatic
    assert (out / "table.md").is_file() and (out / "table.csv").is_file()
    assert (out / "paths.png").stat().st_size > 5000


def test_cli_unknown_rows(dataset, tmp_path):
    res = CliRunner().invoke(
        app, ["benchmark", "imitation", str(dataset), "--out", str(tmp_path / "x"), "--rows", "gpt"]
    )
    assert res.exit_code != 0


def _curve(values):
    return [{"step": 10 * (i + 1), "val_loss": v} for i, v in enumerate(values)]


@pytest.mark.parametrize(
    ("values", "fraction", "expected"),
    [
        ([1.0, 0.5, 0.2, 0.11, 0.1, 0.1], 0.95, 40),  # 0.11 <= 1 - 0.95 * 0.9 = 0.145
        ([1.0, 0.5, 0.2, 0.11, 0.1, 0.1], 1.0, 50),  # the best itself
        ([1.0, 0.5, 0.2, 0.11, 0.1, 0.1], 0.5, 20),
        ([0.3, 0.4, 0.5], 0.95, 10),  # never drops: flat from the start
        ([1.0, 0.2, 0.9, 0.1], 0.8, 20),  # a later spike does not move it
    ],
)
def test_flattening_step(values, fraction, expected):
    assert flattening_step(_curve(values), fraction) == expected


def test_flattening_step_without_validation_and_bad_fraction():
    assert flattening_step([{"step": 5, "val_loss": None}]) is None
    assert flattening_step([]) is None
    with pytest.raises(ValueError, match="fraction"):
        flattening_step(_curve([1.0]), 0.0)
