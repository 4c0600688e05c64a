"""Annotated extraction videos: the annotators, the video writer and `extract --annotate`."""

from __future__ import annotations

import json
import shutil
import sys
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import correlate
from typer.testing import CliRunner

from courtnav.cli.main import app, main
from courtnav.errors import UserError
from courtnav.extract.annotate import (
    BALL_COLOUR,
    COURT_COLOUR,
    HIT_COLOUR,
    MATCHPLAY_COLOUR,
    PLAYER_COLOUR,
    AnnotateConfig,
    BallAnnotator,
    CourtAnnotator,
    HitAnnotator,
    LabelAnnotator,
    MinimapAnnotator,
    PlayerAnnotator,
    annotate_dataset,
    annotate_frame,
    annotated_paths,
    check_annotate_path,
    default_annotators,
    ground_point,
    project_ground,
    write_annotated_video,
)
from courtnav.extract.media import iter_frames, probe, read_audio
from courtnav.geometry import KEYPOINTS, broadcast_camera
from courtnav.synth.writer import MatchSpec, write_match

W, H = 640, 360
GREY = 100
ORACLE = "court,ball,player,hits"


def blank() -> np.ndarray:
    return np.full((H, W, 3), GREY, np.uint8)


def camera(k1: float = -0.03):
    return broadcast_camera(W, H, k1=k1)


def court_row(k1: float = -0.03, **extra) -> dict:
    """A matchplay frame's track row seen by the broadcast camera (H, k1), nothing tracked."""
    row = {
        "video_id": "v",
        "frame": 0,
        "t": 0.0,
        "matchplay": True,
        "H": camera(k1).H.reshape(-1),
        "k1": k1,
        "ball_u": np.nan,
        "ball_v": np.nan,
        "ball_visible": False,
        "player_u": np.nan,
        "player_v": np.nan,
        "player_x": np.nan,
        "player_y": np.nan,
        "hit": False,
    }
    row.update(extra)
    return row


def near(frame: np.ndarray, uv, colour, radius: int = 1, tol: int = 40) -> bool:
    """Whether a pixel within `radius` of `uv` has (nearly) `colour`."""
    u, v = int(round(uv[0])), int(round(uv[1]))
    patch = frame[v - radius : v + radius + 1, u - radius : u + radius + 1].astype(int)
    return bool((np.abs(patch - np.array(colour)).max(axis=2) < tol).any())


# --- annotators ------------------------------------------------------------------------------


@pytest.mark.parametrize("k1", [0.0, -0.03])
def test_court_model_drawn_at_the_projected_keypoints(k1):
    cam = camera(k1)
    frame = CourtAnnotator().annotate(blank(), court_row(k1))
    seen = cam.project(np.column_stack([KEYPOINTS, np.zeros(len(KEYPOINTS))]))
    for uv in seen:
        assert (frame[int(round(uv[1])), int(round(uv[0]))] == COURT_COLOUR).all(), uv
    if k1:
        # The lens moves the near corners by several pixels: nothing is drawn where a plain
        # pinhole projection would put them.
        pinhole = camera(0.0).project(np.array([[-5.485, -11.885, 0.0], [5.485, -11.885, 0.0]]))
        for uv in pinhole:
            assert not near(frame, uv, COURT_COLOUR, radius=0), uv


def test_ball_ring_and_trail():
    ball = BallAnnotator(trail=5)
    path = np.array([[200.0 + 12 * i, 150.0 - 5 * i] for i in range(6)])
    for i, uv in enumerate(path):
        frame = ball.annotate(
            blank(), court_row(frame=i, ball_u=uv[0], ball_v=uv[1], ball_visible=True)
        )
    radius = max(4, round(H / 90))
    assert near(frame, path[-1] + [radius, 0], BALL_COLOUR)
    single = BallAnnotator().annotate(
        blank(), court_row(ball_u=path[0][0], ball_v=path[0][1], ball_visible=True)
    )
    assert (single[int(path[0][1]), int(path[0][0])] == GREY).all()  # a ring, not a disc
    mid = (path[3] + path[4]) / 2
    assert (frame[int(round(mid[1])), int(round(mid[0]))] != GREY).any()  # the trail
    # A lost ball: the ring is gone and the trail fades out of its window.
    for i in range(6, 12):
        frame = ball.annotate(blank(), court_row(frame=i))
    assert (frame == GREY).all()


def test_player_box_foot_point_and_position():
    cam = camera()
    xy = np.array([1.5, -13.0])
    foot = cam.project(np.array([*xy, 0.0]))
    row = court_row(player_u=foot[0], player_v=foot[1], player_x=xy[0], player_y=xy[1])
    player = PlayerAnnotator(size_m=(1.0, 1.5))
    frame = player.annotate(blank(), row)
    assert (frame[int(round(foot[1])), int(round(foot[0]))] == PLAYER_COLOUR).all()
    box = player.box(row, W, H)
    ends = cam.project(np.array([[xy[0] - 0.5, xy[1], 0.0], [xy[0] + 0.5, xy[1], 0.0]]))
    assert box[2] - box[0] == pytest.approx(np.linalg.norm(ends[1] - ends[0]), rel=1e-6)
    assert (box[3] - box[1]) / (box[2] - box[0]) == pytest.approx(1.5 * 1.1, rel=1e-6)
    assert near(frame, (box[0], (box[1] + box[3]) / 2), PLAYER_COLOUR)
    # No H: the foot point alone.
    frame = player.annotate(blank(), {**row, "H": None})
    assert (frame[int(round(foot[1])), int(round(foot[0]))] == PLAYER_COLOUR).all()
    assert not near(frame, (box[0], (box[1] + box[3]) / 2), PLAYER_COLOUR, radius=0)


def test_hit_flash_fades_out():
    hit = HitAnnotator(flash_frames=3)
    corners = []
    for i in range(5):
        frame = hit.annotate(blank(), court_row(frame=i, hit=i == 1))
        corners.append(frame[0, 0].astype(int))
    assert (corners[0] == GREY).all()
    red = [c[2] - c[0] for c in corners]
    assert red[1] > red[2] > red[3] > 0 and red[4] == 0
    assert np.abs(corners[1] - np.array(HIT_COLOUR)).max() < 50


def _changed_rows(frame: np.ndarray) -> int:
    return int((frame != GREY).any(axis=(1, 2)).sum())


def test_labels_matchplay_and_episode():
    label = LabelAnnotator()
    play = label.annotate(blank(), court_row())
    cut = label.annotate(blank(), court_row(matchplay=False))
    green = np.array(MATCHPLAY_COLOUR)

    def greens(f):
        return int((np.abs(f.astype(int) - green).max(axis=2) < 30).sum())

    assert greens(play) > 20 and greens(cut) == 0
    episode = label.annotate(
        blank(), court_row(episode_id="v:0003", episode_status="accepted", episode_flags="")
    )
    flagged = label.annotate(
        blank(), court_row(episode_id="v:0003", episode_status="auto", episode_flags="no_return")
    )
    assert _changed_rows(play) < _changed_rows(episode) < _changed_rows(flagged)


def test_minimap_player_and_ball_ground_point():
    cam = camera()
    minimap = MinimapAnnotator()
    ball_xy = np.array([2.0, 5.0])
    ball_uv = cam.project(np.array([*ball_xy, 0.0]))  # a ball on the ground
    row = court_row(
        ball_u=ball_uv[0], ball_v=ball_uv[1], ball_visible=True, player_x=-1.0, player_y=-12.5
    )
    frame = minimap.annotate(blank(), row)
    x0, y0, w, h = minimap.layout(W, H)
    assert x0 + w < W and y0 + h < H and h == round(0.4 * H)
    player = minimap.court_to_map(np.array([[-1.0, -12.5]]), W, H)[0]
    assert (frame[int(round(player[1])), int(round(player[0]))] == PLAYER_COLOUR).all()
    ball = minimap.court_to_map(ball_xy[None], W, H)[0]
    radius = max(3, h // 60)
    assert near(frame, ball + [radius, 0], BALL_COLOUR)
    # Far baseline up, near baseline down, x to the right.
    ends = minimap.court_to_map(np.array([[0.0, 11.885], [0.0, -11.885], [4.0, 0.0]]), W, H)
    assert ends[0, 1] < ends[1, 1] and ends[2, 0] > (ends[0, 0] + ends[1, 0]) / 2


@settings(max_examples=50, deadline=None)
@given(x=st.floats(-5.5, 5.5), y=st.floats(-12.0, 12.0), k1=st.floats(-0.037, 0.0))
def test_ground_point_inverts_project_ground(x, y, k1):
    cam = camera(k1)
    uv = project_ground(cam.H, k1, np.array([[x, y]]), W, H)[0]
    np.testing.assert_allclose(uv, cam.project(np.array([x, y, 0.0])), atol=1e-6)
    np.testing.assert_allclose(ground_point(cam.H, k1, uv, W, H), [x, y], atol=1e-6)


def test_points_behind_the_camera_and_above_the_horizon_are_nan():
    cam = camera()
    behind = np.array([[0.0, -60.0]])  # the camera is 21 m behind the near baseline
    assert np.isnan(project_ground(cam.H, cam.k1, behind, W, H)).all()
    pinhole = camera(0.0)  # far above the frame, where the lens model does not reach
    assert np.isnan(ground_point(pinhole.H, 0.0, np.array([W / 2, -500.0]), W, H)).all()


EMPTY_ROWS = [
    {},
    {"frame": 3, "H": None, "ball_u": np.nan, "player_u": np.nan},
    {"frame": 3, "H": float("nan"), "k1": float("nan"), "matchplay": False},
    {"frame": 3, "H": np.full(9, np.nan), "ball_u": 10.0, "ball_v": np.nan},
    {"frame": 3, "H": np.zeros(9), "player_u": np.nan, "player_x": 1.0, "player_y": -12.0},
]


@pytest.mark.parametrize("row", EMPTY_ROWS)
@pytest.mark.parametrize(
    "annotator", [CourtAnnotator, BallAnnotator, PlayerAnnotator, HitAnnotator]
)
def test_frames_without_data_pass_through(row, annotator):
    frame = blank()
    assert (annotator().annotate(frame, row) == GREY).all()


@pytest.mark.parametrize("row", EMPTY_ROWS)
def test_every_annotator_copes_with_empty_rows(row):
    out = annotate_frame(blank(), row, default_annotators())
    assert out.shape == (H, W, 3) and out.dtype == np.uint8


@pytest.mark.parametrize(
    "frame",
    [np.zeros((H, W), np.uint8), np.zeros((H, W, 3), np.float32), np.zeros((H, W, 4), np.uint8)],
)
def test_bad_frames_raise(frame):
    with pytest.raises(ValueError, match="frame must be"):
        CourtAnnotator().annotate(frame, court_row())


@pytest.mark.parametrize(
    "kwargs",
    [
        {"trail_frames": -1},
        {"flash_frames": 0},
        {"crf": 60},
        {"preset": "warp"},
        {"minimap_height": 0.95},
        {"player_size_m": (1.0, 0.0)},
        {"trail_frames": 2.5},
    ],
)
def test_bad_config_raises(kwargs):
    with pytest.raises(ValueError):
        AnnotateConfig(**kwargs)


# --- the video writer ------------------------------------------------------------------------


def make_video(path, n: int, fps: Fraction, size=(W, H)) -> None:
    """A plain grey video with a moving bright square, H.264 (FFV1 for odd sizes)."""
    odd = size[0] % 2 or size[1] % 2
    with av.open(str(path), "w") as container:
        stream = container.add_stream("ffv1" if odd else "libx264", rate=fps)
        stream.width, stream.height = size
        stream.pix_fmt = "yuv444p" if odd else "yuv420p"
        for i in range(n):
            img = np.full((size[1], size[0], 3), GREY, np.uint8)
            img[20:40, 10 + 5 * i : 30 + 5 * i] = 250
            frame = av.VideoFrame.from_ndarray(img, format="bgr24")
            frame.pts = i
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)


def video_tracks(n: int, with_track: range) -> pd.DataFrame:
    rows = [court_row(frame=i, t=i / 25.0, matchplay=i % 2 == 0) for i in with_track]
    for r in rows:
        r["video_id"] = "clip"
    return pd.DataFrame(rows)


@pytest.mark.parametrize(
    ("fps", "size", "suffix"),
    [
        (Fraction(25), (W, H), ".mp4"),
        (Fraction(30000, 1001), (W, H), ".mkv"),
        (Fraction(25), (321, 181), ".mp4"),
    ],
)
def test_written_video_has_every_frame_at_the_input_rate(tmp_path, fps, size, suffix):
    video = tmp_path / ("in.mkv" if size[0] % 2 else "in.mp4")
    make_video(video, 12, fps, size)
    tracks = video_tracks(12, range(2, 12))
    out = tmp_path / "sub" / f"annotated{suffix}"
    ticks = []
    result = write_annotated_video(
        video, tracks, out, png_frames=2, progress=lambda d, t: ticks.append(d)
    )
    info = probe(out)
    even = (size[0] + size[0] % 2, size[1] + size[1] % 2)
    assert (info.width, info.height) == even == (result.width, result.height)
    assert info.fps == pytest.approx(float(fps), rel=1e-6)
    assert sum(1 for _ in iter_frames(out)) == 12 == result.frames
    assert result.annotated == 10 and ticks[-1] == 12
    assert len(result.pngs) == 2 and all(p.is_file() for p in result.pngs)
    assert list(tmp_path.glob("sub/.*")) == []  # the temporary file is gone
    assert not info.has_audio and result.audio is None  # a silent source, a silent video
    if size == (W, H):
        frames = [f for _, _, f in iter_frames(out)]
        kp = camera().project(np.array([[0.0, -6.40, 0.0]]))[0]  # near T
        assert near(frames[5], kp, COURT_COLOUR, tol=70)  # annotated (H.264 is lossy)
        assert not near(frames[0], kp, COURT_COLOUR, tol=70)  # no track row: as decoded


def test_png_frames_are_matchplay(tmp_path):
    video = tmp_path / "in.mp4"
    make_video(video, 12, Fraction(25))
    result = write_annotated_video(
        video, video_tracks(12, range(12)), tmp_path / "a.mp4", png_frames=3
    )
    frames = [int(p.stem.split("_")[-1]) for p in result.pngs]
    assert len(frames) == 3 and all(f % 2 == 0 for f in frames)  # matchplay: even frames


TONE_HZ = 440.0
SOUND_RATE = 44100


def sound(seconds: float, rate: int = SOUND_RATE) -> np.ndarray:
    """A tone with seeded noise bursts every 0.25 s: the tone to find by FFT, the bursts (more
    power than the tone) to line the copy up with the source by cross-correlation, which a
    tone alone would match at any whole number of its periods."""
    t = np.arange(int(round(seconds * rate))) / rate
    x = 0.3 * np.sin(2 * np.pi * TONE_HZ * t)
    burst = (t % 0.25) < 0.06
    x[burst] += 0.5 * np.random.default_rng(0).standard_normal(int(burst.sum()))
    return x.astype(np.float32)


def make_sound_video(
    path,
    acodec: str,
    frames: int = 25,
    audio_s: float = 1.0,
    video_start: int = 0,
    fps: int = 25,
) -> None:
    """A 160x90 H.264 video of ``frames`` frames, the first shown ``video_start`` frames in,
    with ``audio_s`` of :func:`sound` in ``acodec`` from time 0."""
    with av.open(str(path), "w") as container:
        video = container.add_stream("libx264", rate=Fraction(fps))
        video.width, video.height, video.pix_fmt = 160, 90, "yuv420p"
        audio = container.add_stream(acodec, rate=SOUND_RATE, layout="stereo")
        x = sound(audio_s)
        step = audio.frame_size or 1024
        for pos in range(0, len(x), step):
            block = np.tile(x[pos : pos + step], (2, 1))
            if audio.format.name == "s16":  # interleaved 16-bit
                block = (block.T.reshape(1, -1) * 32767).astype(np.int16)
            elif audio.format.name == "s32":
                block = (block.T.reshape(1, -1) * 2**31).astype(np.int32)
            frame = av.AudioFrame.from_ndarray(block, format=audio.format.name, layout="stereo")
            frame.sample_rate, frame.pts = SOUND_RATE, pos
            frame.time_base = Fraction(1, SOUND_RATE)
            container.mux(audio.encode(frame))
        container.mux(audio.encode(None))
        for i in range(frames):
            img = np.full((90, 160, 3), GREY, np.uint8)
            img[20:40, 10 + 5 * i : 30 + 5 * i] = 250
            frame = av.VideoFrame.from_ndarray(img, format="bgr24")
            frame.pts = video_start + i
            container.mux(video.encode(frame))
        container.mux(video.encode(None))


def sound_from_first_frame(path) -> np.ndarray:
    """The decoded sound of ``path`` (mono, 44.1 kHz) from where its first frame is shown."""
    x, _ = read_audio(path, SOUND_RATE)
    _, t0, _ = next(iter_frames(path))
    return x[int(round(t0 * SOUND_RATE)) :]


def lag_s(reference: np.ndarray, x: np.ndarray, within_s: float = 0.05) -> tuple[float, float]:
    """How late ``x`` is against ``reference`` (seconds, within +-``within_s``) and the
    normalised correlation there."""
    n = min(len(reference), len(x))
    a, b = reference[:n].astype(float), x[:n].astype(float)
    k = int(within_s * SOUND_RATE)
    c = correlate(b, a, mode="full")[n - 1 - k : n + k]
    best = int(np.argmax(c))
    return (best - k) / SOUND_RATE, float(c[best] / np.sqrt((a @ a) * (b @ b)))


def tone_hz(x: np.ndarray) -> float:
    spectrum = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    return float(np.fft.rfftfreq(len(x), 1 / SOUND_RATE)[np.argmax(spectrum)])


@pytest.mark.parametrize(
    ("acodec", "source", "suffix", "mode"),
    [
        ("aac", "in.mp4", ".mp4", "copy"),
        ("aac", "in.mp4", ".mkv", "copy"),
        ("aac", "in.mp4", ".mov", "copy"),
        ("pcm_s16le", "in.mkv", ".mp4", "aac"),  # MP4 takes no unordered 2-channel PCM
        ("flac", "in.mkv", ".mov", "aac"),  # MOV takes no FLAC
        ("flac", "in.mkv", ".mp4", "copy"),
    ],
)
def test_annotated_video_keeps_the_sound_in_sync(tmp_path, acodec, source, suffix, mode):
    video = tmp_path / source
    make_sound_video(video, acodec)
    out = tmp_path / f"annotated{suffix}"
    ticks = []
    result = write_annotated_video(
        video, video_tracks(25, range(25)), out, progress=lambda d, t: ticks.append((d, t))
    )
    assert result.audio == mode and probe(out).has_audio
    assert ticks == [(i, 25) for i in range(1, 26)]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    got, want = sound_from_first_frame(out), sound_from_first_frame(video)
    # As long as the frames, within a frame (FLAC's packets of 4096 samples excepted: whole
    # packets go in, so their end is within half a packet, 46 ms).
    slack = 2048 / SOUND_RATE if acodec == "flac" and mode == "copy" else 1 / 25
    assert abs(len(got) / SOUND_RATE - result.frames / 25) <= slack
    lag, corr = lag_s(want, got)
    assert abs(lag) <= 0.001 and corr > (0.95 if result.audio == "copy" else 0.8)
    assert tone_hz(got) == pytest.approx(TONE_HZ, abs=2.0)


@pytest.mark.parametrize(("acodec", "suffix"), [("aac", ".mp4"), ("pcm_s16le", ".mp4")])
def test_sound_covers_only_the_frames_span(tmp_path, acodec, suffix):
    """A source whose sound starts 0.2 s before its first frame and runs 0.6 s past its last:
    the annotated video's sound starts and ends with its frames, still in sync."""
    video = tmp_path / ("in.mp4" if acodec == "aac" else "in.mkv")
    make_sound_video(video, acodec, frames=20, audio_s=1.6, video_start=5)
    assert next(iter_frames(video))[1] == pytest.approx(0.2, abs=1e-3)
    out = tmp_path / f"annotated{suffix}"
    result = write_annotated_video(video, video_tracks(20, range(20)), out)
    assert result.frames == 20 and next(iter_frames(out))[1] == pytest.approx(0.0, abs=1e-3)
    got, want = sound_from_first_frame(out), sound_from_first_frame(video)
    assert abs(len(got) / SOUND_RATE - 20 / 25) <= 1 / 25
    lag, corr = lag_s(want, got)
    assert abs(lag) <= 0.001 and corr > (0.95 if result.audio == "copy" else 0.8)


def test_bad_paths_are_user_errors(tmp_path):
    (tmp_path / "file").write_text("x")
    for bad in (tmp_path, tmp_path / "a.txt", tmp_path / "file" / "a.mp4"):
        with pytest.raises(UserError) as info:
            check_annotate_path(bad)
        assert len(str(info.value).splitlines()) == 1
    with pytest.raises(UserError, match="no such file"):
        write_annotated_video(tmp_path / "none.mp4", video_tracks(3, range(3)), tmp_path / "a.mp4")
    with pytest.raises(UserError, match="not a dataset"):
        annotate_dataset(tmp_path / "nothing", tmp_path / "a.mp4")


def test_annotated_paths():
    out = Path("/x/ann.mp4")
    assert annotated_paths(out, ["m"]) == {"m": out}
    assert annotated_paths(out, ["a_match", "b_match"]) == {
        "a_match": out.with_name("ann_a_match.mp4"),
        "b_match": out.with_name("ann_b_match.mp4"),
    }


# --- `courtnav extract --annotate` -----------------------------------------------------------


@pytest.fixture(scope="module")
def matches(tmp_path_factory):
    """Two copies of a 3 s synthetic match in folders a/ and b/ (ids a_match, b_match)."""
    root = tmp_path_factory.mktemp("matches")
    write_match(root / "a", MatchSpec(duration_s=3.0, seed=3, width=W, height=H))
    shutil.copytree(root / "a", root / "b")
    return root


def _extract_args(videos: list[Path], tmp_path: Path) -> list[str]:
    """`courtnav extract VIDEOS --out tmp/ds --oracle ORACLE`, the options after the command."""
    return ["extract", *map(str, videos), "--out", str(tmp_path / "ds"), "--oracle", ORACLE]


def test_cli_extract_annotate_end_to_end(matches, tmp_path):
    out = tmp_path / "ann" / "video.mp4"
    res = CliRunner().invoke(
        app,
        [
            *_extract_args([matches / "a" / "match.mp4"], tmp_path),
            "--annotate",
            str(out),
            "--annotate-frames",
            "2",
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    (entry,) = summary["annotated"]
    truth = pd.read_parquet(matches / "a" / "truth.parquet")
    info = probe(out)
    assert entry["path"] == str(out) and entry["frames"] == len(truth) == info.n_frames
    assert (info.width, info.height, info.fps) == (W, H, 25.0)
    assert info.has_audio and entry["audio"] == "copy"  # the match's AAC, as it was
    assert (
        len(entry["pngs"]) == 2
        and len(list((tmp_path / "ann" / "video_frames").glob("*.png"))) == 2
    )


def test_cli_annotate_several_videos_one_file_each(matches, tmp_path):
    out = tmp_path / "ann.mp4"
    videos = [matches / d / "match.mp4" for d in ("a", "b")]
    res = CliRunner().invoke(app, [*_extract_args(videos, tmp_path), "--annotate", str(out)])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in tmp_path.glob("*.mp4")) == ["ann_a_match.mp4", "ann_b_match.mp4"]
    assert "annotated a_match" in res.stdout


@pytest.mark.parametrize(
    "args",
    [
        ["--annotate", "{tmp}"],
        ["--annotate", "{tmp}/out.txt"],
        ["--annotate-frames", "2"],
    ],
)
def test_cli_bad_annotate_options_are_one_line_errors(matches, tmp_path, monkeypatch, capsys, args):
    argv = ["courtnav", *_extract_args([matches / "a" / "match.mp4"], tmp_path)]
    monkeypatch.setattr(sys, "argv", argv + [a.format(tmp=tmp_path) for a in args])
    with pytest.raises(SystemExit) as exit_info:
        main()
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("courtnav: error:") and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "ds").exists()  # it failed before extracting anything
