"""The audio hit detector: features, onsets, evaluation, training, model files, detection."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal
from typer.testing import CliRunner

from courtnav.cli.hits import app
from courtnav.errors import UserError
from courtnav.extract.hit_context import ContextConfig
from courtnav.extract.hits import (
    MODEL_FORMAT,
    HitDetectConfig,
    HitDetector,
    HitFeatureConfig,
    HitTrainConfig,
    attack_contrast,
    audible_hits,
    augment,
    clip_windows,
    evaluate_hits,
    frame_features,
    refine_onsets,
    valid_centres,
    window_features,
)
from courtnav.synth.audio import bounce_sound, hit_sound

SR = 22050
CFG = HitFeatureConfig()


def noise(rng: np.random.Generator, n: int, dbfs: float = -65.0) -> np.ndarray:
    return (10 ** (dbfs / 20) * rng.standard_normal(n)).astype(np.float32)


def place(x: np.ndarray, sound: np.ndarray, t: float, gain_db: float = 0.0) -> None:
    i = int(round(t * SR))
    m = min(len(sound), len(x) - i)
    x[i : i + m] += 10 ** (gain_db / 20) * sound[:m]


def write_clean_clips(root: Path, n_each: int, seed: int) -> Path:
    """Hand-made layout: hits and bounces over faint noise, labels.csv with onsets."""
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True, exist_ok=True)
    rows = []
    for k in range(2 * n_each):
        x = noise(rng, int(0.3 * SR))
        onset = float(rng.uniform(0.08, 0.15))
        if k % 2 == 0:
            place(x, hit_sound(rng, SR, rng.uniform(15, 40)), onset, rng.uniform(-20, -6))
            rows.append((f"c{k:03d}.wav", "hit", f"{onset:.6f}"))
        else:
            place(x, bounce_sound(rng, SR, rng.uniform(8, 25)), onset, rng.uniform(-18, -6))
            rows.append((f"c{k:03d}.wav", "none", ""))
        sf.write(root / rows[-1][0], x, SR, subtype="PCM_16")
    with open(root / "labels.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(("file", "label", "onset_s"))
        writer.writerows(rows)
    return root


def clean_track(seed: int, duration: float = 8.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hits every ~1.1 s with a bounce 0.45 s after each: (x, hit times, bounce times)."""
    rng = np.random.default_rng(seed)
    x = noise(rng, int(duration * SR))
    hits = np.arange(0.5, duration - 0.6, 1.1) + rng.uniform(-0.05, 0.05)
    bounces = hits + 0.45
    for t in hits:
        place(x, hit_sound(rng, SR, rng.uniform(15, 40)), t, rng.uniform(-16, -6))
    for t in bounces:
        place(x, bounce_sound(rng, SR, rng.uniform(10, 25)), t, rng.uniform(-16, -6))
    return x, hits, bounces


TINY = HitTrainConfig(epochs=20, augment_copies=1, mix_copies=0, overlay_copies=0, seed=3)


@pytest.fixture(scope="module")
def clean_clips(tmp_path_factory) -> Path:
    return write_clean_clips(tmp_path_factory.mktemp("clips") / "clean", 40, seed=1)


@pytest.fixture(scope="module")
def few_clips(tmp_path_factory) -> Path:
    return write_clean_clips(tmp_path_factory.mktemp("clips") / "few", 8, seed=2)


@pytest.fixture(scope="module")
def tiny(clean_clips) -> HitDetector:
    return HitDetector.train(clean_clips, training=TINY)


# -- configs ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("cls", "kwargs", "match"),
    [
        (HitFeatureConfig, {"n_fft": 500}, "n_fft"),
        (HitFeatureConfig, {"hop_s": 0.0}, "hop_s"),
        (HitFeatureConfig, {"pre_s": 0.2}, "pre_s"),
        (HitFeatureConfig, {"n_mfcc": 50}, "n_mfcc"),
        (HitFeatureConfig, {"fmax": 20000.0}, "fmax"),
        (HitFeatureConfig, {"attack_bands_hz": (300.0, 200.0)}, "attack_bands_hz"),
        (HitFeatureConfig, {"sample_rate": 2000}, "sample_rate"),
        (HitDetectConfig, {"threshold": 1.0}, "threshold"),
        (HitDetectConfig, {"nms_s": -0.1}, "nms_s"),
        (HitDetectConfig, {"min_contrast_db": math.nan}, "min_contrast_db"),
        (HitDetectConfig, {"refine_s": 0.5}, "refine_s"),
        (HitTrainConfig, {"epochs": 0}, "epochs"),
        (HitTrainConfig, {"dropout": 1.0}, "dropout"),
        (HitTrainConfig, {"val_fraction": 0.6}, "val_fraction"),
        (HitTrainConfig, {"negative_gap_frames": 1}, "negative_gap_frames"),
        (HitTrainConfig, {"negative_weight": 0.0}, "negative_weight"),
        (HitTrainConfig, {"adapt_weight": -0.1}, "adapt_weight"),
        (HitTrainConfig, {"adapt_windows": 0}, "adapt_windows"),
    ],
)
def test_configs_validate(cls, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cls(**kwargs)


# -- features --------------------------------------------------------------------------------


def test_frame_and_window_shapes():
    x = noise(np.random.default_rng(0), SR // 2, -30)
    frames = frame_features(x, CFG)
    assert frames.shape == (1 + len(x) // CFG.hop_length, CFG.frame_dim)
    assert frames.dtype == np.float32 and np.all(np.isfinite(frames))
    centres = valid_centres(len(x), CFG)
    assert centres[0] >= CFG.n_pre and centres[-1] + CFG.n_window - CFG.n_pre <= len(frames)
    windows = window_features(frames, centres, CFG)
    assert windows.shape == (len(centres), CFG.dim)
    mel = windows.reshape(len(centres), CFG.n_window, CFG.frame_dim)[:, :, : CFG.n_mels]
    # Every band is measured from the window's own floor.
    np.testing.assert_allclose(mel.min(axis=1), 0.0, atol=1e-4)
    with pytest.raises(ValueError, match="window"):
        window_features(frames, np.array([0]), CFG)


def test_windows_ignore_the_broadcast_level():
    rng = np.random.default_rng(1)
    x = noise(rng, SR, -40)
    place(x, hit_sound(rng, SR), 0.5, -10)
    centres = valid_centres(len(x), CFG)
    quiet = window_features(frame_features(x, CFG), centres, CFG)
    loud = window_features(frame_features(10 ** (20 / 20) * x, CFG), centres, CFG)
    # Log-mel, MFCC and attack columns are relative; chroma is normalised per frame.
    np.testing.assert_allclose(quiet, loud, atol=0.05)


@settings(max_examples=15, deadline=None)
@given(t=st.floats(0.1, 0.9), search=st.sampled_from([0.01, 0.03]))
def test_refine_finds_the_attack(t, search):
    rng = np.random.default_rng(int(t * 1e6))
    x = noise(rng, SR, -45)
    place(x, hit_sound(rng, SR), t, -12)
    guess = t + rng.uniform(-0.8, 0.8) * search
    (refined,) = refine_onsets(x, SR, np.array([guess]), search)
    # Inside the sound's build-up (1-8 ms), where its sharpest rise is, and never before
    # the sound starts: measured over 800 cases, 0.04-4.7 ms after it, 99 % within 3.1 ms.
    assert -0.0005 < refined - t < 0.006


def test_attack_contrast_prefers_a_lone_transient():
    attack = np.full(300, 5.0)
    attack[200] = 25.0  # a lone sharp attack
    attack[10:100:2] = 22.0  # one among many like it (claps in applause)
    contrast = attack_contrast(attack, np.array([200, 50]), 50)
    assert contrast[0] == pytest.approx(20.0)
    assert contrast[1] == pytest.approx(0.0)


def test_augment_keeps_length_range_and_is_seeded():
    x = noise(np.random.default_rng(2), int(0.3 * SR), -30)
    place(x, hit_sound(np.random.default_rng(3), SR), 0.1, -6)
    a = augment(x, SR, np.random.default_rng(7), onset_s=0.1)
    b = augment(x, SR, np.random.default_rng(7), onset_s=0.1)
    assert a.shape == x.shape and a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)
    np.testing.assert_array_equal(a, b)


def test_clip_windows_label_the_onset():
    rng = np.random.default_rng(4)
    x = noise(rng, int(0.3 * SR), -50)
    place(x, hit_sound(rng, SR), 0.12, -6)
    feats, labels = clip_windows(x, "hit", 0.12, CFG, jitter_frames=1, negative_gap_frames=4)
    assert feats.shape == (len(labels), CFG.dim)
    assert labels.sum() == 3
    _, none_labels = clip_windows(x, "none", None, CFG)
    assert none_labels.sum() == 0 and len(none_labels) > 0
    # A hit without a known onset is taken at the clip's sharpest attack.
    _, guessed = clip_windows(x, "hit", None, CFG)
    np.testing.assert_array_equal(guessed, labels)


# -- evaluation ------------------------------------------------------------------------------


def test_evaluate_hits_one_to_one():
    r = evaluate_hits([1.0, 1.01, 2.5], [1.005, 3.0], tolerance=0.04)
    assert (r["tp"], r["fp"], r["fn"]) == (1, 2, 1)
    assert r["precision"] == pytest.approx(1 / 3) and r["recall"] == pytest.approx(0.5)
    assert r["f1"] == pytest.approx(0.4)
    assert abs(r["offsets"][0]) <= 0.005


def test_evaluate_hits_maximises_pairs():
    # Greedy nearest-first would pair 1.03 with 1.0 and leave 1.06 unmatched.
    r = evaluate_hits([1.03, 1.07], [1.0, 1.06], tolerance=0.04)
    assert r["tp"] == 2
    np.testing.assert_allclose(r["offsets"], [0.03, 0.01])


@pytest.mark.parametrize(
    ("pred", "true", "expected"),
    [([], [], (1.0, 1.0, 1.0)), ([], [1.0], (1.0, 0.0, 0.0)), ([1.0], [], (0.0, 1.0, 0.0))],
)
def test_evaluate_hits_empty(pred, true, expected):
    r = evaluate_hits(pred, true)
    assert (r["precision"], r["recall"], r["f1"]) == expected


@settings(max_examples=40, deadline=None)
@given(
    true=st.lists(st.floats(0, 100), min_size=0, max_size=12, unique=True),
    jitter=st.floats(-0.039, 0.039),
)
def test_evaluate_hits_shifted_copy_is_perfect(true, jitter):
    true = np.sort(np.asarray(true))
    # Keep the truth apart so that each prediction has one true hit within tolerance.
    true = true[np.concatenate([[True], np.diff(true) > 0.1])] if len(true) else true
    r = evaluate_hits(true + jitter, true)
    assert r["f1"] == 1.0 and r["tp"] == len(true)
    np.testing.assert_allclose(r["offsets"], jitter, atol=1e-9)


def test_evaluate_hits_rejects_nan():
    with pytest.raises(ValueError, match="pred_times"):
        evaluate_hits([np.nan], [1.0])
    with pytest.raises(ValueError, match="tolerance"):
        evaluate_hits([1.0], [1.0], tolerance=0.0)


# -- training and detection ------------------------------------------------------------------


def test_tiny_model_separates_hits_from_bounces(tiny):
    assert tiny.info["val_hit_recall"] >= 0.8 and tiny.info["val_none_accuracy"] >= 0.99
    for seed in (11, 12):
        x, hits, bounces = clean_track(seed)
        pred = tiny.detect(x, SR)
        r = evaluate_hits(pred, hits, tolerance=0.04)
        # 40 clean clips of each and no augmentation cover few of the hits' timbres (strings,
        # ball's pop, click, each of random weight): this model misses one hit in 14.
        assert r["tp"] >= len(hits) - 1, (pred, hits)
        assert r["fp"] == 0, (pred, bounces)
        # Refined to the attack: far tighter than the frame hop.
        assert np.max(np.abs(r["offsets"])) < 0.003


def test_detect_accepts_stereo_and_other_rates(tiny):
    x, hits, _ = clean_track(13, duration=4.0)
    stereo = np.stack([x, x], axis=1)
    import librosa

    up = librosa.resample(stereo.T, orig_sr=SR, target_sr=48000).T
    pred = tiny.detect(up, 48000)
    assert evaluate_hits(pred, hits)["f1"] == 1.0
    assert tiny.detect(np.zeros(100, np.float32), SR).shape == (0,)
    with pytest.raises(ValueError, match="NaN"):
        tiny.detect(np.full(SR, np.nan), SR)
    with pytest.raises(ValueError, match="samples"):
        tiny.detect(np.zeros((2, 3, 4)), SR)


def test_training_is_reproducible(few_clips):
    quick = HitTrainConfig(epochs=2, augment_copies=1, mix_copies=1, overlay_copies=1, seed=5)
    a = HitDetector.train(few_clips, training=quick)
    b = HitDetector.train(few_clips, training=quick)
    for (ka, va), (kb, vb) in zip(
        a.model.state_dict().items(), b.model.state_dict().items(), strict=True
    ):
        assert ka == kb and torch.equal(va, vb)
    np.testing.assert_array_equal(a.mean, b.mean)
    assert a.info["history"] == b.info["history"]


def test_train_reports_progress(few_clips):
    seen = []
    HitDetector.train(
        few_clips, training=HitTrainConfig(epochs=2), progress=lambda *a: seen.append(a)
    )
    assert [s[:2] for s in seen] == [(1, 2), (2, 2)]
    assert all(np.isfinite(s[2]) and np.isfinite(s[3]) for s in seen)


def test_train_adapts_to_broadcast_sound(few_clips):
    quick = HitTrainConfig(epochs=2, augment_copies=1, mix_copies=0, overlay_copies=0, seed=5)
    x, _, _ = clean_track(21, duration=5.0)
    dull = signal.sosfilt(signal.butter(2, 3000, fs=SR, output="sos"), x).astype(np.float32)
    plain = HitDetector.train(few_clips, training=quick)
    adapted = HitDetector.train(
        few_clips, training=replace(quick, adapt_windows=300), adapt_to=[(dull, SR)]
    )
    info = adapted.info["adapted"]
    assert info["tracks"] == 1 and info["seconds"] == pytest.approx(5.0, abs=0.01)
    assert info["windows"] == 300  # the limit: a 5 s track has some 490
    # The same clips were held out for validation as without adaptation.
    assert adapted.info["val_windows"] == plain.info["val_windows"]
    assert "adapted" not in plain.info
    with pytest.raises(UserError, match="shorter than one window"):
        HitDetector.train(few_clips, training=quick, adapt_to=[(dull[:500], SR)])


def test_train_needs_both_labels(tmp_path, clean_clips):
    with pytest.raises(UserError, match="labels.csv"):
        HitDetector.train(tmp_path)
    only = tmp_path / "only_hits"
    only.mkdir()
    rows = list(csv.reader(open(clean_clips / "labels.csv")))
    with open(only / "labels.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(rows[0])
        for row in rows[1:]:
            if row[1] == "hit":
                (only / row[0]).write_bytes((clean_clips / row[0]).read_bytes())
                writer.writerow(row)
    with pytest.raises(UserError, match="no 'none' clips"):
        HitDetector.train(only)


# -- model files -----------------------------------------------------------------------------


def test_save_load_round_trip(tiny, tmp_path):
    path = tiny.save(tmp_path / "m.safetensors")
    loaded = HitDetector.load(path)
    assert loaded.features == tiny.features and loaded.detection == tiny.detection
    x, _, _ = clean_track(14, duration=3.0)
    np.testing.assert_array_equal(loaded.probabilities(x, SR)[1], tiny.probabilities(x, SR)[1])
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as f:
        meta = f.metadata()
    assert meta["format"] == MODEL_FORMAT
    config = json.loads(meta["config"])
    assert config["features"]["n_mfcc"] == CFG.n_mfcc and config["hidden"] == [256, 128]
    assert not path.read_bytes().startswith(b"\x80")  # not a pickle


def _rewrite(tiny, path: Path, tensors=None, metadata=None) -> Path:
    from safetensors import safe_open
    from safetensors.torch import save_file

    src = tiny.save(path.with_name("src.safetensors"))
    with safe_open(str(src), framework="pt") as f:
        meta = dict(f.metadata())
        data = {k: f.get_tensor(k) for k in f.keys()}
    save_file(
        tensors(data) if tensors else data, str(path), metadata=metadata(meta) if metadata else meta
    )
    return path


@pytest.mark.parametrize(
    ("case", "match"),
    [
        ("garbage", "not a safetensors file"),
        ("truncated", "not a safetensors file"),
        ("foreign", "not a courtnav hit detector"),
        ("version", "version"),
        ("bad_json", "corrupt"),
        ("missing_tensor", "corrupt"),
        ("wrong_shape", "corrupt"),
    ],
)
def test_load_rejects_bad_files(tiny, tmp_path, case, match):
    path = tmp_path / f"{case}.safetensors"
    if case == "garbage":
        path.write_bytes(b"\x80\x04not a model at all" * 10)
    elif case == "truncated":
        data = tiny.save(tmp_path / "ok.safetensors").read_bytes()
        path.write_bytes(data[: len(data) // 3])
    elif case == "foreign":
        _rewrite(tiny, path, metadata=lambda m: {"format": "something-else"})
    elif case == "version":
        _rewrite(tiny, path, metadata=lambda m: {**m, "version": "99"})
    elif case == "bad_json":
        _rewrite(tiny, path, metadata=lambda m: {**m, "config": "{not json"})
    elif case == "missing_tensor":
        _rewrite(tiny, path, tensors=lambda d: {k: v for k, v in d.items() if k != "feature_std"})
    else:
        _rewrite(tiny, path, tensors=lambda d: {**d, "feature_mean": torch.zeros(3)})
    with pytest.raises(UserError, match=match) as info:
        HitDetector.load(path)
    assert path.name in str(info.value)


def test_load_missing_file(tmp_path):
    with pytest.raises(UserError, match="no such model file"):
        HitDetector.load(tmp_path / "none.safetensors")


# -- rally context ---------------------------------------------------------------------------


def write_clean_tracks(root: Path, seeds) -> Path:
    """`clean_track`s as FLAC beside labels.csv (file,t): the rally tracks layout."""
    root.mkdir(parents=True, exist_ok=True)
    rows = []
    for seed in seeds:
        x, hits, _ = clean_track(seed, duration=12.0)
        name = f"track_{seed}.flac"
        sf.write(root / name, x, SR, subtype="PCM_16", format="FLAC")
        rows += [(name, f"{t:.6f}") for t in hits]
    with open(root / "labels.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(("file", "t"))
        writer.writerows(rows)
    return root


@pytest.fixture(scope="module")
def with_context(tiny, tmp_path_factory) -> HitDetector:
    root = tmp_path_factory.mktemp("rallies")
    detector = HitDetector.load(tiny.save(root / "tiny.safetensors"))
    # Without the sure rule: a bounce of these tracks has a window P(hit) over 0.98 for
    # the tiny classifier, and these tests are of what the context itself tells apart.
    config = ContextConfig(sure_threshold=None)
    detector.fit_context(write_clean_tracks(root / "tracks", (21, 22, 23, 24)), config=config)
    return detector


def test_fit_context_picks_its_threshold_by_cross_validation(with_context):
    info = with_context.info["context"]
    assert info["tracks"] == 4 and info["folds"] == 4
    assert with_context.context.config.threshold == info["threshold"]
    assert info["cv_f1"] == 1.0
    for seed in (25, 26):
        x, hits, bounces = clean_track(seed)
        pred = with_context.detect(x, SR)
        r = evaluate_hits(pred, hits)
        assert r["f1"] == 1.0, (pred, hits, bounces)
        assert np.max(np.abs(r["offsets"])) < 0.003


def test_context_survives_save_and_load(with_context, tiny, tmp_path):
    path = with_context.save(tmp_path / "ctx.safetensors")
    loaded = HitDetector.load(path)
    assert loaded.context.config == with_context.context.config
    np.testing.assert_array_equal(loaded.context.weight, with_context.context.weight)
    x, _, _ = clean_track(27)
    np.testing.assert_array_equal(loaded.detect(x, SR), with_context.detect(x, SR))
    assert loaded.detect(np.zeros(100, np.float32), SR).shape == (0,)  # too short for a window
    # Without it, detection is the plain peak picking of the same classifier.
    np.testing.assert_array_equal(loaded.detect(x, SR, use_context=False), tiny.detect(x, SR))
    # A model saved without a context loads without one.
    assert HitDetector.load(tiny.save(tmp_path / "plain.safetensors")).context is None


def test_train_fits_the_context_from_a_rallies_folder(few_clips, tmp_path):
    import shutil

    clips = tmp_path / "clips"
    shutil.copytree(few_clips, clips)
    write_clean_tracks(clips / "rallies", (31, 32))
    seen = []
    detector = HitDetector.train(
        clips,
        training=HitTrainConfig(epochs=2, seed=1),
        context_progress=lambda *a: seen.append(a),
    )
    assert detector.context is not None and detector.info["context"]["tracks"] == 2
    assert seen == [(1, 2), (2, 2)]
    res = CliRunner().invoke(
        app, ["train", str(clips), "--out", str(tmp_path / "m.st"), "--epochs", "2"]
    )
    assert res.exit_code == 0, res.output
    assert "rally context from 2 tracks" in res.stdout
    assert HitDetector.train(few_clips, training=HitTrainConfig(epochs=2)).context is None


def test_fit_context_errors(tiny, tmp_path):
    detector = HitDetector.load(tiny.save(tmp_path / "m.safetensors"))
    with pytest.raises(UserError, match="labels.csv is missing"):
        detector.fit_context(tmp_path / "absent")
    root = write_clean_tracks(tmp_path / "no_hits", (41,))
    (root / "labels.csv").write_text("file,t\ntrack_41.flac,\n")
    with pytest.raises(UserError, match="cannot fit the rally context"):
        detector.fit_context(root)
    assert detector.context is None
    with pytest.raises(ValueError, match="folds"):
        detector.fit_context(root, folds=1)


# -- command line ----------------------------------------------------------------------------


def write_rally_video(path: Path, x: np.ndarray) -> Path:
    """A 32x32 black video with mono AAC sound `x` at SR."""
    import av

    with av.open(str(path), "w") as container:
        v = container.add_stream("libx264", rate=10)
        v.width, v.height, v.pix_fmt = 32, 32, "yuv420p"
        a = container.add_stream("aac", rate=SR, layout="mono")
        for i in range(int(len(x) / SR * 10)):
            frame = av.VideoFrame.from_ndarray(np.zeros((32, 32, 3), np.uint8), format="bgr24")
            frame.pts = i
            for packet in v.encode(frame):
                container.mux(packet)
        for packet in v.encode():
            container.mux(packet)
        for pos in range(0, len(x), 1024):
            block = np.ascontiguousarray(x[None, pos : pos + 1024])
            frame = av.AudioFrame.from_ndarray(block, format="fltp", layout="mono")
            frame.sample_rate, frame.pts = SR, pos
            for packet in a.encode(frame):
                container.mux(packet)
        for packet in a.encode():
            container.mux(packet)
    return path


def test_cli_train(few_clips, tmp_path):
    clips = few_clips
    model = tmp_path / "hits.safetensors"
    res = CliRunner().invoke(
        app, ["train", str(clips), "--out", str(model), "--epochs", "2", "--seed", "4", "--json"]
    )
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    assert summary["model"] == str(model) and summary["clips"] == 16
    assert summary["context"] is None  # no rallies/ beside the clips
    assert HitDetector.load(model).info["training"]["seed"] == 4
    res = CliRunner().invoke(app, ["train", str(tmp_path / "absent"), "--out", str(model)])
    assert isinstance(res.exception, UserError)


def test_cli_train_adapts_to_a_video(few_clips, tmp_path):
    video = write_rally_video(tmp_path / "rally.mp4", clean_track(22, duration=3.0)[0])
    model = tmp_path / "hits.safetensors"
    args = ["train", str(few_clips), "--out", str(model), "--epochs", "1", "--json"]
    res = CliRunner().invoke(app, [*args, "--adapt", str(video)])
    assert res.exit_code == 0, res.output
    adapted = json.loads(res.stdout.strip().splitlines()[-1])["adapted"]
    assert adapted["tracks"] == 1 and adapted["seconds"] == pytest.approx(3.0, abs=0.1)
    assert HitDetector.load(model).info["adapted"] == adapted
    res = CliRunner().invoke(app, [*args, "--adapt", str(tmp_path / "absent.mp4")])
    assert isinstance(res.exception, UserError) and "absent.mp4" in str(res.exception)


def test_cli_detect(tiny, tmp_path):
    x, hits, _ = clean_track(15, duration=5.0)
    video = write_rally_video(tmp_path / "rally.mp4", x)
    model = tiny.save(tmp_path / "tiny.safetensors")
    res = CliRunner().invoke(app, ["detect", str(video), "--model", str(model), "--json"])
    assert res.exit_code == 0, res.output
    found = json.loads(res.stdout)["hits"]
    assert found == sorted(found)
    assert evaluate_hits(found, hits)["f1"] == 1.0
    res = CliRunner().invoke(app, ["detect", str(video), "--model", str(model)])
    assert res.exit_code == 0 and f"{len(hits)} hits" in res.stdout
    res = CliRunner().invoke(app, ["detect", str(video), "--model", str(tmp_path / "absent")])
    assert isinstance(res.exception, UserError)


def test_cli_detect_with_and_without_the_context(with_context, tmp_path):
    x, _, _ = clean_track(16, duration=5.0)
    video = write_rally_video(tmp_path / "rally.mp4", x)
    model = with_context.save(tmp_path / "ctx.safetensors")
    # A context threshold so high that it keeps nothing tells the two paths apart.
    args = ["detect", str(video), "--model", str(model), "--json", "--threshold", "0.99"]
    for flags, use_context in (([], True), (["--no-context"], False)):
        res = CliRunner().invoke(app, [*args, *flags])
        assert res.exit_code == 0, res.output
        want = with_context.detect_file(video, 0.99, use_context=use_context)
        np.testing.assert_allclose(json.loads(res.stdout)["hits"], want, atol=1e-4)
    assert len(with_context.detect_file(video, 0.99, use_context=False)) > len(
        with_context.detect_file(video, 0.99)
    )


# -- synthetic matches and real broadcasts (slow: they train the full detector) --------------


@pytest.fixture(scope="module")
def synthetic_model(tmp_path_factory) -> HitDetector:
    from courtnav.synth.audio import write_hit_clips
    from courtnav.synth.rally_tracks import RALLIES_DIR, write_rally_tracks

    # The defaults of `courtnav synth hits` (2,400 + 4,800 clips, 32 five-minute tracks).
    clips = write_hit_clips(tmp_path_factory.mktemp("synthetic") / "clips", 2400, 4800, seed=1)
    write_rally_tracks(clips / RALLIES_DIR, 32, 300.0, seed=1)
    return HitDetector.train(clips, training=HitTrainConfig(epochs=12))


def test_audible_hits_needs_a_rise_over_the_rest():
    rng = np.random.default_rng(4)
    n = 2 * SR
    hits_only = np.zeros(n, np.float32)
    click = hit_sound(rng, SR, 30.0, "flat")
    place(hits_only, click, 0.5, -20.0)  # well over the noise below
    place(hits_only, click, 1.5, -75.0)  # under it
    full = hits_only + noise(rng, n, -60.0)
    assert audible_hits(full, hits_only, np.array([0.5, 1.5]), SR).tolist() == [True, False]
    with pytest.raises(ValueError, match="length"):
        audible_hits(full[:-1], hits_only, np.array([0.5]), SR)


@pytest.mark.slow
def test_hits_in_held_out_matches(synthetic_model):
    from courtnav.synth.audio import AudioParams, render_audio
    from courtnav.synth.rally import generate_match

    totals = {"all": [0, 0, 0], "audible": [0, 0, 0]}
    offsets = []
    # Training clips and tracks used seed 1 (the tracks' matches are drawn from seeds of
    # 100,000 and up); these matches are only ever evaluated on.
    for seed in range(7001, 7013):
        script = generate_match(300.0, 25.0, seed)
        full = render_audio(script, 300.0, 48000, seed=seed)
        hits_only = render_audio(
            script, 300.0, 48000, seed=seed, params=AudioParams(layers=("hits",))
        )
        true = script.events.loc[script.events["kind"] == "hit", "t"].to_numpy()
        pred = synthetic_model.detect(full, 48000)
        r = evaluate_hits(pred, true)
        offsets.append(r["offsets"])
        totals["all"] = [
            a + b for a, b in zip(totals["all"], (r["tp"], r["fp"], r["fn"]), strict=True)
        ]
        # Predictions at an inaudible hit count neither way; inaudible hits are not missed.
        heard = audible_hits(full, hits_only, true, 48000)
        near_faint = np.array([np.min(np.abs(true[~heard] - p), initial=1.0) <= 0.04 for p in pred])
        r = evaluate_hits(pred[~near_faint] if len(pred) else pred, true[heard])
        totals["audible"] = [
            a + b for a, b in zip(totals["audible"], (r["tp"], r["fp"], r["fn"]), strict=True)
        ]
    f1 = {k: 2 * tp / (2 * tp + fp + fn) for k, (tp, fp, fn) in totals.items()}
    offsets = np.abs(np.concatenate(offsets))
    print(
        f"\nheld-out matches: {totals} F1 {f1}; |offset| median {np.median(offsets) * 1e3:.2f} ms"
    )
    # Measured (bench/bench_hits.py on these 12 matches, models of three training seeds with
    # the rally context from 32 tracks): F1 all 0.956-0.959, audible 0.962-0.966; without
    # the context 0.918-0.927; this test's own training run: 0.959 / 0.966 (328 / 1 / 27).
    # The goal is 0.95; the bound leaves room for the spread of training runs.
    assert f1["all"] >= 0.94
    assert f1["audible"] >= 0.945
    assert np.percentile(offsets, 95) < 0.005


# Hits identified by hand in the shared ATP clips (audio time, s): sharp broadband onsets whose
# racket contact is seen 40-100 ms earlier in the frames (the broadcast sound lags).
CLEAR_REAL_HITS = {
    "atp_artlabss_3": [1.484],  # serve
    "atp_artlabss_4": [0.088, 1.971],  # serve; near player's running forehand
    "atp_artlabss_8": [0.625],  # near player's forehand
}


@pytest.mark.slow
@pytest.mark.real
def test_real_broadcasts_get_no_flood_of_detections(real, synthetic_model):
    """Whatever it finds, the detector must not fire on crowd noise all through a real clip:
    rallies have a hit every 0.7-1.5 s."""
    for name, hits in CLEAR_REAL_HITS.items():
        clip = real / "tennis" / "clips" / f"{name}.mp4"
        found = synthetic_model.detect_file(clip)
        assert len(found) <= 2 * len(hits) + 2, (name, found)


@pytest.mark.slow
@pytest.mark.real
@pytest.mark.xfail(
    reason="open gap, measured: the detector trained on synthetic clips (AAC-coded, with "
    "ClipVariety) gave these 4 clear real hits P(hit) 0.02, 0.10, 0.05, 0.28 and found 2 of "
    "the 23 marked in bench/real_events.py; with session 9's renderer (training seed 0) "
    "0.97, 0.99, 0.09, 0.27 and 4 of 23, the rally context turning down hits it is sure of; "
    "with session 10's context (seed 0) 6 of 23, yet of these four only atp_artlabss_3's "
    "serve (atp_artlabss_4's is timed 63 ms late, at 0.151 s); strict, so closing the gap "
    "fails this marker and it must then become a plain test",
    strict=True,
)
def test_clear_hits_in_real_broadcasts(real, synthetic_model):
    for name, hits in CLEAR_REAL_HITS.items():
        clip = real / "tennis" / "clips" / f"{name}.mp4"
        found = synthetic_model.detect_file(clip)
        r = evaluate_hits(found, hits, tolerance=0.04)
        assert r["recall"] == 1.0, (name, found, hits)
