"""Write a synthetic broadcast match: match.mp4 (H.264 + AAC), truth, events and meta.

Frames are rendered and encoded one at a time, so memory does not grow with the match length.
Everything is written into a hidden partial directory first and moved into place at the end,
`meta.json` last: a directory with a `meta.json` holds a complete match.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pandas as pd

from courtnav import __version__
from courtnav.synth.audio import aac_bit_rate, render_audio
from courtnav.synth.director import BroadcastPlan, plan_broadcast, replay_view
from courtnav.synth.rally import MatchScript, generate_match
from courtnav.synth.render import FrameState, MatchplayRenderer
from courtnav.synth.scenes import CutawayRenderer, dissolve, replay_badge, replay_wipe
from courtnav.synth.styles import get_style

SCHEMA_VERSION = 1
SAMPLE_RATE = 48000
MATCH_AAC_KBPS = 128.0  # the match sound's AAC bit rate
ALLOWED_FPS = (25.0, 30.0, 50.0)
MIN_SIZE, MAX_SIZE = (640, 360), (1920, 1080)
# Broadcast cameras shoot sport with a short shutter: real frames show ball streaks of about
# 1/100 s of flight, not a whole frame interval.
EXPOSURE_S = 0.01


@dataclass(frozen=True)
class MatchSpec:
    """What to render. Validated on construction so a bad option fails before any work."""

    duration_s: float
    seed: int = 0
    style: str = "olympic_blue"
    width: int = 1280
    height: int = 720
    fps: float = 25.0
    crf: int = 23

    def __post_init__(self) -> None:
        if not self.duration_s > 0:
            raise ValueError(f"duration must be > 0 s, got {self.duration_s}")
        if float(self.fps) not in ALLOWED_FPS:
            raise ValueError(f"fps must be one of {ALLOWED_FPS}, got {self.fps}")
        if not (
            MIN_SIZE[0] <= self.width <= MAX_SIZE[0] and MIN_SIZE[1] <= self.height <= MAX_SIZE[1]
        ):
            raise ValueError(
                f"size must lie between {MIN_SIZE[0]}x{MIN_SIZE[1]} and "
                f"{MAX_SIZE[0]}x{MAX_SIZE[1]}, got {self.width}x{self.height}"
            )
        if self.width % 2 or self.height % 2:
            raise ValueError(f"H.264 needs an even size, got {self.width}x{self.height}")
        get_style(self.style)


def parse_size(text: str) -> tuple[int, int]:
    """'1280x720' -> (1280, 720), with a clear error for anything else."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.isdigit() for p in parts):
        raise ValueError(f"size must look like 1280x720, got {text!r}")
    return int(parts[0]), int(parts[1])


def state_at(script: MatchScript, t: float) -> FrameState:
    """The script's state at any time t, interpolated between frames (replays run slow)."""
    fps = float(script.fps)
    n = len(script.t)
    x = min(max(t * fps, 0.0), n - 1.0)
    i0 = int(np.floor(x))
    i1 = min(i0 + 1, n - 1)
    w = x - i0

    def lerp(arr: np.ndarray) -> np.ndarray:
        a, b = arr[i0], arr[i1]
        return a if w == 0 else (1 - w) * a + w * b

    players = lerp(script.player_state).copy()
    # Headings interpolate the short way round.
    dh = np.angle(np.exp(1j * (script.player_state[i1, :, 2] - script.player_state[i0, :, 2])))
    players[:, 2] = script.player_state[i0, :, 2] + w * dh
    return FrameState(
        t=t,
        ball_position=lerp(script.ball_position),
        ball_velocity=lerp(script.ball_velocity),
        players=players,
        swing=lerp(script.swing),
        handedness=np.array([p.handedness for p in script.players_at(t)], dtype=np.float64),
        score_text=str(script.score_text[i0]),
    )


class BroadcastComposer:
    """Turns (script, plan) into the frame on air and its ground truth, frame by frame."""

    def __init__(self, script: MatchScript, plan: BroadcastPlan, style_name: str, seed: int):
        style = get_style(style_name)
        self.script, self.plan, self.style = script, plan, style
        self.main = MatchplayRenderer(style, plan.width, plan.height, seed)
        self.replay = MatchplayRenderer(style, plan.width, plan.height, seed + 1)
        self.cutaway = CutawayRenderer(style, plan.width, plan.height, seed + 2)
        self._replay_views: dict[int, object] = {}

    def _replay_camera(self, shot_i: int):
        """The replay angle of a shot, aimed once at where the replayed play happens (a
        camera that re-aimed every frame would cost a background rebuild each time)."""
        if shot_i not in self._replay_views:
            shot, script = self.plan.shots[shot_i], self.script
            t0 = shot.replay_t0
            t1 = t0 + shot.replay_rate * (shot.end - shot.start) / self.plan.fps
            frames = slice(int(t0 * self.plan.fps), int(np.ceil(t1 * self.plan.fps)) + 1)
            ball = script.ball_position[frames]
            players = script.player_state[frames, :, :2].reshape(-1, 2)
            if np.isfinite(ball).all(axis=1).any():
                look = np.nanmean(ball, axis=0)
            else:
                look = np.array([*np.nanmean(players, axis=0), 0.5])
            base = self.plan.replay_cameras[shot.replay_camera]
            self._replay_views[shot_i] = replay_view(base, look)
        return self._replay_views[shot_i]

    def _shot_image(self, shot_i: int, frame: int) -> tuple[np.ndarray, dict]:
        plan, script = self.plan, self.script
        shot = plan.shots[shot_i]
        fps = plan.fps
        if shot.kind == "matchplay":
            camera = plan.main_cameras[frame]
            state = state_at(script, frame / fps)
            out = self.main.render(camera, state, exposure=EXPOSURE_S)
            return out.image, _truth(camera, state, out)
        if shot.kind == "replay":
            t_show = shot.replay_t0 + shot.replay_rate * (frame - shot.start) / fps
            state = state_at(script, t_show)
            camera = self._replay_camera(shot_i)
            out = self.replay.render(camera, state, exposure=shot.replay_rate * EXPOSURE_S)
            image = replay_badge(out.image, self.style)
            truth = _truth(camera, state, out)
            truth["replay_t"] = t_show
            return image, truth
        image = self.cutaway.render(
            shot.kind, (frame - shot.start) / fps, shot.seed, (shot.end - shot.start) / fps
        )
        return image, {}

    def frame(self, frame: int) -> tuple[np.ndarray, dict]:
        """(H, W, 3) BGR image on air at `frame` and its truth row."""
        shot_i = int(self.plan.shot_index[frame])
        shot = self.plan.shots[shot_i]
        image, truth = self._shot_image(shot_i, frame)
        k = frame - shot.start
        if shot.dissolve and shot_i > 0 and k < shot.dissolve:
            before, truth_before = self._shot_image(shot_i - 1, frame)
            alpha = (k + 1) / (shot.dissolve + 1)
            image = dissolve(before, image, alpha)
            if alpha < 0.5:
                truth = truth_before
        progress = self.plan.wipe_progress[frame]
        if np.isfinite(progress):
            image = replay_wipe(image, float(progress), self.style)
        label = str(self.plan.scene[frame])
        row = {
            "frame": frame,
            "t": frame / self.plan.fps,
            "scene": label,
            "shot": shot_i,
            "point_id": int(self.script.point_id[frame]),
            "in_play": bool(self.script.in_play[frame]),
        }
        row.update(_empty_truth() | truth)
        return image, row


def _empty_truth() -> dict:
    nan = float("nan")
    row: dict = {
        "P": None,
        "k1": nan,
        "replay_t": nan,
        "ball_x": nan,
        "ball_y": nan,
        "ball_z": nan,
        "ball_u": nan,
        "ball_v": nan,
        "ball_visible": False,
    }
    for side in ("near", "far"):
        row |= {
            f"{side}_x": nan,
            f"{side}_y": nan,
            f"{side}_heading": nan,
            f"{side}_u": nan,
            f"{side}_v": nan,
        }
    return row


def _truth(camera, state: FrameState, out) -> dict:
    row = {"P": camera.P.reshape(-1).tolist(), "k1": float(camera.k1)}
    ball = np.asarray(state.ball_position, dtype=np.float64)
    row |= {
        "ball_x": ball[0],
        "ball_y": ball[1],
        "ball_z": ball[2],
        "ball_u": float(out.ball_pixel[0]),
        "ball_v": float(out.ball_pixel[1]),
        "ball_visible": bool(out.ball_visible),
    }
    for i, side in enumerate(("near", "far")):
        row |= {
            f"{side}_x": float(state.players[i, 0]),
            f"{side}_y": float(state.players[i, 1]),
            f"{side}_heading": float(state.players[i, 2]),
            f"{side}_u": float(out.player_pixels[i, 0]),
            f"{side}_v": float(out.player_pixels[i, 1]),
        }
    return row


def _encode_audio(stream, container, audio: np.ndarray, upto: int, pos: int) -> int:
    """Encode samples [pos, upto) of (N, 2) audio in codec-sized chunks; returns new pos."""
    chunk = 1024
    while pos < min(upto, len(audio)):
        block = np.ascontiguousarray(audio[pos : pos + chunk].T, dtype=np.float32)
        frame = av.AudioFrame.from_ndarray(block, format="fltp", layout="stereo")
        frame.sample_rate = SAMPLE_RATE
        frame.pts = pos
        for packet in stream.encode(frame):
            container.mux(packet)
        pos += block.shape[1]
    return pos


def write_match(
    out_dir: Path, spec: MatchSpec, progress: Callable[[int, int], None] | None = None
) -> dict:
    """Render the match of `spec` into `out_dir`; returns the meta dictionary written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    partial = out_dir / f".partial-{os.getpid()}"
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir()
    try:
        meta = _write_into(partial, spec, progress)
        for name in ("match.mp4", "truth.parquet", "events.parquet", "points.parquet"):
            (partial / name).replace(out_dir / name)
        tmp = out_dir / "meta.json.tmp"
        tmp.write_text(json.dumps(meta, indent=2))
        tmp.replace(out_dir / "meta.json")
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    return meta


def _write_into(folder: Path, spec: MatchSpec, progress) -> dict:
    fps = float(spec.fps)
    script = generate_match(spec.duration_s, fps, spec.seed)
    plan = plan_broadcast(script, spec.width, spec.height, seed=spec.seed + 7919)
    audio = render_audio(script, spec.duration_s, SAMPLE_RATE, seed=spec.seed)
    composer = BroadcastComposer(script, plan, spec.style, spec.seed)

    rows = []
    with av.open(str(folder / "match.mp4"), "w") as container:
        video = container.add_stream("libx264", rate=Fraction(fps).limit_denominator(1001))
        video.width, video.height, video.pix_fmt = spec.width, spec.height, "yuv420p"
        video.options = {"preset": "veryfast", "crf": str(spec.crf)}
        sound = container.add_stream("aac", rate=SAMPLE_RATE, layout="stereo")
        # Set, not left to FFmpeg's default (128 kbit/s today): the training clips' codec
        # variety (ClipVariety.codec_kbps) is drawn around this rate.
        sound.bit_rate = aac_bit_rate(MATCH_AAC_KBPS)
        apos = 0
        for f in range(plan.n_frames):
            image, row = composer.frame(f)
            rows.append(row)
            vf = av.VideoFrame.from_ndarray(image, format="bgr24")
            vf.pts = f
            for packet in video.encode(vf):
                container.mux(packet)
            apos = _encode_audio(sound, container, audio, round((f + 1) / fps * SAMPLE_RATE), apos)
            if progress is not None:
                progress(f + 1, plan.n_frames)
        apos = _encode_audio(sound, container, audio, len(audio), apos)
        for packet in video.encode():
            container.mux(packet)
        for packet in sound.encode():
            container.mux(packet)

    truth = pd.DataFrame(rows)
    truth.to_parquet(folder / "truth.parquet", index=False)
    script.events.to_parquet(folder / "events.parquet", index=False)
    script.points.to_parquet(folder / "points.parquet", index=False)
    scenes = truth["scene"].value_counts(normalize=True).to_dict()
    return {
        "schema_version": SCHEMA_VERSION,
        "courtnav_version": __version__,
        "spec": asdict(spec),
        "n_frames": plan.n_frames,
        "fps": fps,
        "sample_rate": SAMPLE_RATE,
        "scene_fraction": {k: round(float(v), 4) for k, v in scenes.items()},
        "n_points": len(script.points),
        "n_hits": int((script.events["kind"] == "hit").sum()),
        "n_bounces": int((script.events["kind"] == "bounce").sum()),
        "main_camera_centre": plan.main_cameras[0].centre.tolist(),
        "main_camera_k1": plan.main_cameras[0].k1,
        "players": [asdict(p) for p in script.players],
        "shots": len(plan.shots),
    }
