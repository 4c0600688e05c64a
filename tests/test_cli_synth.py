"""`courtnav synth ...` as a user runs it."""

from __future__ import annotations

import json
import subprocess
import sys


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "courtnav.cli.main", "synth", *args],
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_synth_match_json(tmp_path):
    out = tmp_path / "m"
    res = run(
        "match",
        "--out",
        str(out),
        "--minutes",
        "0.1",
        "--seed",
        "2",
        "--size",
        "640x360",
        "--style",
        "clay",
        "--json",
    )
    assert res.returncode == 0, res.stderr
    meta = json.loads(res.stdout)
    assert meta["n_frames"] == 150 and meta["spec"]["style"] == "clay"
    assert (out / "match.mp4").stat().st_size > 10_000


def test_synth_hits(tmp_path):
    out = tmp_path / "clips"
    res = run(
        "hits", "--out", str(out), "--n-hits", "5", "--n-non-hits", "7",
        "--tracks", "1", "--track-seconds", "10", "--json",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    labels = (out / "labels.csv").read_text().splitlines()
    assert len(labels) == 1 + 5 + 7 and summary["hits"] == 5 and summary["tracks"] == 1
    assert sorted(p.name for p in (out / "rallies").iterdir()) == ["labels.csv", "track_000.flac"]


def test_bad_options_are_one_line_errors(tmp_path):
    for args in (["--size", "big"], ["--fps", "24"], ["--style", "grass"]):
        res = run("match", "--out", str(tmp_path / "x"), "--minutes", "0.1", *args)
        assert res.returncode == 2, args
        assert res.stderr.startswith("courtnav: error:") and "Traceback" not in res.stderr
        assert len(res.stderr.strip().splitlines()) == 1
