"""The `courtnav` command as a user runs it."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from courtnav import __version__


def run(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "courtnav.cli.main", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


def test_help_lists_commands():
    res = run("--help")
    assert res.returncode == 0
    for command in ("demo", "synth", "extract", "hits", "ball", "train", "review", "benchmark"):
        assert command in res.stdout


def test_version():
    res = run("--version")
    assert res.returncode == 0
    assert res.stdout.strip() == f"courtnav {__version__}"


def test_demo_json(tmp_path):
    out = tmp_path / "demo"
    res = run("demo", "--out", str(out), "--launches", "3", "--seed", "1", "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert len(summary["launches"]) == 3
    assert 0.0 <= summary["success_rate"] <= 1.0
    assert (out / "chase.png").stat().st_size > 10_000
    assert json.loads((out / "summary.json").read_text()) == summary
    for row in summary["launches"]:
        assert row["chair_top_speed_mps"] <= 4.34 + 1e-9
        assert row["success"] == (row["min_distance_m"] <= summary["success_radius_m"])


def test_demo_table(tmp_path):
    res = run("demo", "--out", str(tmp_path / "d"), "--launches", "2")
    assert res.returncode == 0, res.stderr
    assert "success rate" in res.stdout


@pytest.mark.parametrize("args", [("demo", "--launches", "0"), ("nonsense",)])
def test_bad_options_exit_non_zero(args):
    res = run(*args)
    assert res.returncode != 0
    assert "Traceback" not in res.stderr


def test_demo_out_is_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    res = run("demo", "--out", str(f))
    assert res.returncode == 2
    assert res.stderr.strip().startswith("courtnav: error:")
    assert str(f) in res.stderr
    assert "Traceback" not in res.stderr
