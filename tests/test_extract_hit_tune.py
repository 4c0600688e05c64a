"""Tuning the hit detector on marked hits of the user's own sound: windows, training, CLI."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from scipy import signal
from typer.testing import CliRunner

from courtnav.cli.hits import app
from courtnav.errors import UserError
from courtnav.extract.hit_context import ContextConfig
from courtnav.extract.hit_tune import MarkedTrack, TuneConfig, marked_windows, tune_detector
from courtnav.extract.hits import HitDetector, HitFeatureConfig
from courtnav.synth.audio import bounce_sound, hit_sound, read_hit_clips
from test_extract_hits import (
    SR,
    TINY,
    clean_track,
    noise,
    place,
    write_clean_clips,
    write_clean_tracks,
)

CFG = HitFeatureConfig()
FAST = TuneConfig(epochs=3, marked_weight=20, synthetic_clips=40)


def other_room(seed: int, duration: float = 8.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sound unlike the clean training clips: dull, slow hits (low-passed at 1 kHz, a 15 ms
    rise) and bright bounces over louder noise, a hit every ~1.1 s and a bounce 0.45 s after
    each: (x, hit times, bounce times)."""
    rng = np.random.default_rng(seed)
    x = noise(rng, int(duration * SR), dbfs=-45.0)
    hits = np.arange(0.5, duration - 0.6, 1.1) + rng.uniform(-0.05, 0.05)
    sos = signal.butter(4, 1000.0, btype="lowpass", fs=SR, output="sos")
    rise = int(0.015 * SR)
    for t in hits:
        sound = hit_sound(rng, SR, rng.uniform(15, 40))
        sound[:rise] *= np.linspace(0.0, 1.0, rise) ** 2
        place(x, signal.sosfilt(sos, sound).astype(np.float32), t, rng.uniform(-12, -4))
    for t in hits + 0.45:
        place(x, bounce_sound(rng, SR, rng.uniform(10, 25)), t, rng.uniform(-16, -6))
    return x, hits, hits + 0.45


def p_at(detector: HitDetector, x: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The highest P(hit) within 20 ms of each of `times`: `(K,)`."""
    t, p = detector.probabilities(x, SR)
    return np.array([p[np.abs(t - s) <= 0.02].max() for s in times])


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> Path:
    return write_clean_clips(tmp_path_factory.mktemp("clips") / "clean", 40, seed=1)


@pytest.fixture(scope="module")
def tiny(clean) -> HitDetector:
    return HitDetector.train(clean, training=TINY)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"epochs": 0}, "epochs"),
        ({"marked_weight": 0}, "marked_weight"),
        ({"synthetic_clips": -1}, "synthetic_clips"),
        ({"learning_rate": 0.0}, "learning_rate"),
        ({"snap_s": 0.5}, "snap_s"),
        ({"negative_gap_frames": 1}, "negative_gap_frames"),
        ({"negative_weight": float("nan")}, "negative_weight"),
        ({"seed": True}, "seed"),
    ],
)
def test_config_validates(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TuneConfig(**kwargs)


def test_marked_windows_snap_to_the_attack_and_label_around_it():
    x, hits, _ = clean_track(5)
    # Marks placed by ear: 20 ms late.
    windows, labels, onsets = marked_windows(MarkedTrack(x, SR, hits + 0.02), CFG, TuneConfig())
    assert np.all(np.abs(onsets - hits) <= 0.003)
    assert windows.shape == (len(labels), CFG.dim)
    # Three hit windows per mark (its frame +-1), none within 2-3 frames of it.
    assert int(labels.sum()) == 3 * len(hits)
    # The bounces are non-hits: every frame of the track is a window but those near a mark.
    frames = len(range(0, len(x), CFG.hop_length))
    assert len(labels) - labels.sum() > frames - 7 * len(hits) - 20


def test_marked_windows_without_marks_are_all_non_hits():
    x, _, _ = other_room(6, duration=2.0)
    _, labels, onsets = marked_windows(MarkedTrack(x, SR, np.zeros(0)), CFG, TuneConfig())
    assert onsets.size == 0 and labels.size > 100 and not labels.any()


def test_tuning_on_marked_hits_hears_them_on_another_track(tiny, clean):
    synthetic = read_hit_clips(clean)
    x_mark, hits_mark, _ = other_room(11)
    x_test, hits_test, bounces_test = other_room(12)
    before = p_at(tiny, x_test, hits_test)
    tuned = tune_detector(tiny, [MarkedTrack(x_mark, SR, hits_mark)], synthetic, FAST)
    after = p_at(tuned, x_test, hits_test)
    assert np.median(before) < 0.5, "the room should be new to the tiny detector"
    assert np.median(after) > 0.8
    # It learnt the hits, not "anything loud": the bounces between them stay non-hits.
    assert np.median(p_at(tuned, x_test, bounces_test)) < 0.2
    # The training domain is kept: its clean hits are still heard.
    x_clean, hits_clean, _ = clean_track(13)
    assert np.median(p_at(tuned, x_clean, hits_clean)) > 0.8
    # A copy: the detector given is unchanged, the normalisation shared.
    assert np.allclose(p_at(tiny, x_test, hits_test), before)
    assert np.array_equal(tuned.mean, tiny.mean) and tuned.info["tuned"]["hits"] == len(hits_mark)


def test_tuning_is_deterministic_per_seed(tiny, clean):
    synthetic = read_hit_clips(clean)
    x, hits, _ = other_room(21, duration=4.0)
    marked = [MarkedTrack(x, SR, hits)]
    a, b = (tune_detector(tiny, marked, synthetic, FAST) for _ in range(2))
    c = tune_detector(tiny, marked, synthetic, TuneConfig(**{**FAST.__dict__, "seed": 1}))
    pa, pb, pc = (d.probabilities(x, SR)[1] for d in (a, b, c))
    assert np.array_equal(pa, pb)
    assert not np.array_equal(pa, pc)


def test_tuning_without_marked_hits_is_an_error(tiny):
    x, _, _ = other_room(31, duration=2.0)
    with pytest.raises(UserError, match="no windows of both kinds"):
        tune_detector(tiny, [MarkedTrack(x, SR, np.zeros(0))], (), FAST)


def write_marked(root: Path, seeds: tuple[int, ...]) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    rows = []
    for seed in seeds:
        x, hits, _ = other_room(seed, duration=4.0)
        name = f"room_{seed}.wav"
        sf.write(root / name, x, SR, subtype="PCM_16")
        rows += [(name, f"{t:.4f}") for t in hits]
    with open(root / "labels.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(("file", "t"))
        writer.writerows(rows)
    return root


def test_cli_tune_writes_a_model_that_loads(tiny, clean, tmp_path):
    model = tiny.save(tmp_path / "tiny.safetensors")
    marked = write_marked(tmp_path / "marked", (41, 42))
    out = tmp_path / "tuned.safetensors"
    result = CliRunner().invoke(
        app,
        ["tune", str(model), str(marked), "--clips", str(clean), "--out", str(out)]
        + ["--epochs", "2", "--json"],
    )
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["tracks"] == 2 and summary["hits"] == 6 and summary["context"] is None
    loaded = HitDetector.load(out)
    assert loaded.info["tuned"]["config"]["epochs"] == 2


def test_cli_tune_refits_the_rally_context_unless_kept(tiny, clean, tmp_path):
    clips = tmp_path / "clips"
    shutil.copytree(clean, clips)
    write_clean_tracks(clips / "rallies", (21, 22))
    with_context = HitDetector.load(tiny.save(tmp_path / "tiny.safetensors"))
    # A low candidate floor: the tuned tiny network gives most clean bounces P(hit) under
    # the default 0.05, and a context needs candidates of both kinds.
    config = ContextConfig(candidate_threshold=0.005, sure_threshold=None)
    with_context.fit_context(clips / "rallies", config)
    model = with_context.save(tmp_path / "ctx.safetensors")
    marked = write_marked(tmp_path / "marked", (41,))
    runs = {}
    for flags in ([], ["--keep-context"]):
        out = tmp_path / f"tuned{len(flags)}.safetensors"
        result = CliRunner().invoke(
            app,
            ["tune", str(model), str(marked), "--clips", str(clips), "--out", str(out)]
            + ["--epochs", "2", "--json", *flags],
        )
        assert result.exit_code == 0, result.output
        runs[len(flags)] = (
            json.loads(result.stdout.strip().splitlines()[-1]),
            HitDetector.load(out),
        )
    (refit, refitted), (keep, kept) = runs[0], runs[1]
    assert refit["context"] == "refitted" and keep["context"] == "kept"
    assert np.array_equal(kept.context.weight, with_context.context.weight)
    assert not np.array_equal(refitted.context.weight, with_context.context.weight)
    assert refitted.info["context"]["tracks"] == 2
    assert refitted.context.config.candidate_threshold == 0.005


@pytest.mark.parametrize(
    ("labels", "match"),
    [
        ("file,t\nmissing.wav,1.0\n", "does not exist"),
        ("file,t\nroom_41.wav,99.0\n", "outside the track"),
        ("name,time\nroom_41.wav,1.0\n", "header"),
    ],
)
def test_cli_tune_bad_marks_are_user_errors(tiny, clean, tmp_path, labels, match):
    model = tiny.save(tmp_path / "tiny.safetensors")
    marked = write_marked(tmp_path / "marked", (41,))
    (marked / "labels.csv").write_text(labels)
    result = CliRunner().invoke(
        app,
        ["tune", str(model), str(marked), "--clips", str(clean), "--out", str(tmp_path / "o")],
    )
    # The CLI's entry point prints a UserError as one line and exits 1.
    assert result.exit_code != 0 and isinstance(result.exception, UserError)
    assert match in str(result.exception) and "\n" not in str(result.exception)
    assert not (tmp_path / "o").exists()
