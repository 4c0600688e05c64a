"""A whole synthetic broadcast written to disk: video, audio, truth, events, meta."""

from __future__ import annotations

import json

import av
import numpy as np
import pandas as pd
import pytest

from courtnav.geometry import Camera
from courtnav.synth.audio import render_audio
from courtnav.synth.rally import generate_match
from courtnav.synth.writer import SAMPLE_RATE, MatchSpec, parse_size, write_match

SPEC = MatchSpec(duration_s=14.0, seed=4, width=640, height=360, fps=25.0)


@pytest.fixture(scope="module")
def match_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("match")
    write_match(out, SPEC)
    return out


def test_files_and_meta(match_dir):
    names = {p.name for p in match_dir.iterdir()}
    assert {"match.mp4", "truth.parquet", "events.parquet", "points.parquet", "meta.json"} <= names
    assert not any(n.startswith(".partial") for n in names)
    meta = json.loads((match_dir / "meta.json").read_text())
    assert meta["n_frames"] == 350 and meta["spec"]["seed"] == 4
    truth = pd.read_parquet(match_dir / "truth.parquet")
    assert len(truth) == meta["n_frames"]
    with av.open(str(match_dir / "match.mp4")) as c:
        video = c.streams.video[0]
        assert (video.width, video.height) == (640, 360)
        assert video.codec_context.name == "h264"
        assert c.streams.audio[0].codec_context.name == "aac"
        # The encoder's average over a short file lands near the rate it was set to.
        assert abs(c.streams.audio[0].bit_rate - 128000) < 0.15 * 128000
        assert sum(1 for _ in c.decode(video=0)) == meta["n_frames"]


def test_truth_pixels_are_the_projection_of_truth_3d(match_dir):
    truth = pd.read_parquet(match_dir / "truth.parquet")
    rows = truth[truth["scene"].isin(["matchplay", "replay"]) & truth["ball_x"].notna()]
    assert len(rows) > 20
    for row in rows.iloc[:: max(1, len(rows) // 40)].itertuples():
        cam = Camera.from_projection(np.asarray(row.P).reshape(3, 4), 640, 360, k1=row.k1)
        uv = cam.project(np.array([row.ball_x, row.ball_y, row.ball_z]))
        np.testing.assert_allclose(uv, [row.ball_u, row.ball_v], atol=1e-6)
        feet = cam.project(np.array([row.near_x, row.near_y, 0.0]))
        assert np.linalg.norm(feet - [row.near_u, row.near_v]) < 3.0


def test_cutaways_carry_no_camera(match_dir):
    truth = pd.read_parquet(match_dir / "truth.parquet")
    cut = truth[truth["scene"].isin(["crowd", "closeup", "graphic"])]
    assert cut["P"].isna().all() and not cut["ball_visible"].any()


def test_audio_is_aligned_to_the_script(match_dir):
    # Decoded AAC must line up with the rendered track sample for sample: the hit onsets the
    # audio tests time to 1 ms are then where the events say in the file as well.
    script = generate_match(SPEC.duration_s, SPEC.fps, SPEC.seed)
    rendered = render_audio(script, SPEC.duration_s, SAMPLE_RATE, seed=SPEC.seed)[:, 0]
    with av.open(str(match_dir / "match.mp4")) as c:
        decoded = np.concatenate([f.to_ndarray()[0] for f in c.decode(audio=0)])
    n = min(len(rendered), len(decoded))
    a, b = rendered[:n], decoded[:n]
    lags = np.arange(-96, 97)
    corr = [np.dot(a[max(0, -k) : n - max(0, k)], b[max(0, k) : n - max(0, -k)]) for k in lags]
    assert lags[int(np.argmax(corr))] == 0
    hits = script.events[script.events["kind"] == "hit"]
    assert len(hits) >= 2
    events = pd.read_parquet(match_dir / "events.parquet")
    np.testing.assert_allclose(events[events["kind"] == "hit"]["t"], hits["t"])


def test_same_seed_same_truth(match_dir, tmp_path):
    write_match(tmp_path, SPEC)
    a = pd.read_parquet(match_dir / "truth.parquet")
    b = pd.read_parquet(tmp_path / "truth.parquet")
    pd.testing.assert_frame_equal(a, b)


def test_interrupted_write_leaves_nothing_half_written(tmp_path):
    def boom(done, total):
        if done == 30:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_match(tmp_path, MatchSpec(duration_s=4.0, width=640, height=360), progress=boom)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "kwargs",
    [
        {"duration_s": 0},
        {"fps": 24},
        {"width": 3840},
        {"height": 200},
        {"style": "grass"},
        {"width": 641},
    ],
)
def test_bad_spec_raises(kwargs):
    with pytest.raises(ValueError):
        MatchSpec(**({"duration_s": 10.0} | kwargs))


@pytest.mark.parametrize("text", ["1280", "axb", "1280x", "12x7x3"])
def test_bad_size_text(text):
    with pytest.raises(ValueError, match="1280x720"):
        parse_size(text)
