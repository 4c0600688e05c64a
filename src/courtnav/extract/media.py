"""Reading broadcast video and its sound with PyAV: probe, stream frames, read the audio track.

Every time returned here is on one clock: seconds from the start of the container (the
earliest start of its streams), so a hit heard at `t` in `read_audio`'s samples and a frame
shown at `t` by `iter_frames` are the same instant. A file that is missing, not a video,
corrupt or truncated raises `UserError` naming the file, as does `read_audio` on a file with no
sound.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import av
import librosa
import numpy as np

from courtnav.errors import UserError

# A decoder that stops this many frames (and this fraction) short of the count in the container
# header has hit the end of a truncated file; FFmpeg itself only logs "partial file" and stops.
_TRUNCATION_FRAMES = 2
_TRUNCATION_FRACTION = 0.02


class NoAudioError(UserError):
    """The file has no sound track (so its hits cannot be heard)."""


@dataclass(frozen=True)
class VideoInfo:
    """What `probe` finds: frame size, rate, length (n_frames is the header's count, or
    duration x fps where the header has none) and the first audio stream's sample rate (None
    without sound)."""

    path: Path
    width: int
    height: int
    fps: float
    n_frames: int
    duration_s: float
    has_audio: bool
    sample_rate: int | None


def _check_path(path: str | os.PathLike) -> Path:
    p = Path(path)
    if not p.exists():
        raise UserError(f"{p}: no such file")
    if not p.is_file():
        raise UserError(f"{p}: not a file")
    if p.stat().st_size == 0:
        raise UserError(f"{p}: empty file, not a video")
    return p


@contextmanager
def _open(path: Path) -> Iterator[av.container.InputContainer]:
    """The container, with every FFmpeg failure turned into a UserError naming the file."""
    try:
        container = av.open(str(path), mode="r")
    except (av.error.FFmpegError, UnicodeDecodeError, OSError) as exc:
        raise UserError(
            f"{path}: cannot be read as a video ({exc.__class__.__name__}: {exc})"
        ) from exc
    try:
        yield container
    except av.error.FFmpegError as exc:
        raise UserError(f"{path}: corrupt media ({exc.__class__.__name__}: {exc})") from exc
    finally:
        container.close()


def time_origin(container) -> float:
    """Time zero of the container in seconds: the earliest stream start."""
    if container.start_time is not None:
        return container.start_time / av.time_base
    starts = [
        float(s.start_time * s.time_base) for s in container.streams if s.start_time is not None
    ]
    return min(starts, default=0.0)


def _video_stream(container, path: Path):
    if not container.streams.video:
        raise UserError(f"{path}: has no video stream")
    return container.streams.video[0]


def _fps(stream) -> float:
    rate = stream.average_rate or stream.guessed_rate or stream.base_rate
    if not rate or float(rate) <= 0:
        raise UserError("video stream has no frame rate")
    return float(rate)


def _duration(container, stream) -> float:
    if stream.duration is not None and stream.time_base is not None:
        return float(stream.duration * stream.time_base)
    if container.duration is not None:
        return container.duration / av.time_base
    return float("nan")


def probe(path: str | os.PathLike) -> VideoInfo:
    """The size, rate, length and sound of the video at `path`.

    Decodes the first frame, so a file whose header parses but whose data does not decode is
    reported here rather than midway through a pipeline. Raises UserError naming the file
    when it is missing, not a video, corrupt or truncated.
    """
    p = _check_path(path)
    with _open(p) as container:
        stream = _video_stream(container, p)
        try:
            fps = _fps(stream)
        except UserError as exc:
            raise UserError(f"{p}: {exc}") from None
        duration = _duration(container, stream)
        n_frames = int(stream.frames) if stream.frames else 0
        if n_frames <= 0 and np.isfinite(duration):
            n_frames = int(round(duration * fps))
        first = next(container.decode(stream), None)
        if first is None:
            raise UserError(f"{p}: the video stream holds no decodable frame (truncated?)")
        _check_complete(container, stream, fps, p)
        width = int(stream.codec_context.width or first.width)
        height = int(stream.codec_context.height or first.height)
        audio = container.streams.audio
        sample_rate = int(audio[0].codec_context.sample_rate) if audio else None
        return VideoInfo(
            path=p,
            width=width,
            height=height,
            fps=fps,
            n_frames=n_frames,
            duration_s=duration if np.isfinite(duration) else n_frames / fps,
            has_audio=bool(audio),
            sample_rate=sample_rate,
        )


def _check_complete(container, stream, fps: float, path: Path) -> None:
    """UserError unless the packets run to the end the header promises.

    Seeks to the last keyframe before the stream's end and reads (without decoding) the
    packets from there: a file cut short ends before its last frame. Cheap for broadcast
    video, which has a keyframe every second or two.
    """
    if stream.duration is None or stream.time_base is None:
        return
    start = stream.start_time or 0
    end = start + stream.duration
    slack = max(3.0 / fps, _TRUNCATION_FRACTION * float(stream.duration * stream.time_base))
    try:
        container.seek(end, stream=stream, backward=True)
    except av.error.FFmpegError:
        return  # not seekable: iter_frames still checks the count as it decodes
    last = None
    for packet in container.demux(stream):
        if packet.pts is not None:
            last = packet.pts if last is None else max(last, packet.pts)
    if last is None or float((end - last) * stream.time_base) > slack:
        reached = float(((last or start) - start) * stream.time_base)
        total = float(stream.duration * stream.time_base)
        raise UserError(f"{path}: truncated: its data ends at {reached:.2f} s of {total:.2f} s")


def _short_of(expected: int, got: int) -> bool:
    return expected > 0 and got < expected - max(
        _TRUNCATION_FRAMES, _TRUNCATION_FRACTION * expected
    )


def iter_frames(path: str | os.PathLike, step: int = 1) -> Iterator[tuple[int, float, np.ndarray]]:
    """Every `step`-th decoded frame of the video: `(frame_index, t, bgr (H, W, 3) uint8)`.

    Streams: the file is decoded once, front to back, and frames between the yielded ones are
    decoded but not converted. `frame_index` counts decoded frames from 0 (repeated frames of a
    frame-rate conversion are frames too); `t` is the frame's presentation time in seconds on
    the clock of `read_audio` (index / fps where a frame carries no timestamp). Raises
    UserError naming the file for an unreadable file, a decoding error, or a file that ends
    well before the frame count in its header (truncated).
    """
    if isinstance(step, bool) or not isinstance(step, int | np.integer) or step < 1:
        raise ValueError(f"step must be an int >= 1, got {step!r}")
    p = _check_path(path)
    with _open(p) as container:
        stream = _video_stream(container, p)
        stream.thread_type = "AUTO"
        fps = _fps(stream)
        origin = time_origin(container)
        expected = int(stream.frames or 0)
        index = -1
        for index, frame in enumerate(container.decode(stream)):
            if index % step:
                continue
            t = float(frame.time) - origin if frame.time is not None else index / fps
            yield index, t, frame.to_ndarray(format="bgr24")
        if index < 0:
            raise UserError(f"{p}: the video stream holds no decodable frame (truncated?)")
        if _short_of(expected, index + 1):
            raise UserError(
                f"{p}: truncated: decoded {index + 1} frames of the {expected} in its header"
            )


def read_audio(
    path: str | os.PathLike, sample_rate: int = 22050, mono: bool = True
) -> tuple[np.ndarray, int]:
    """The sound track of `path`, resampled: `(samples, sample_rate)`.

    `samples` is float32 `(N,)` (the channels averaged) with `mono`, else `(N, C)`. Sample 0
    is time 0 of `iter_frames`' clock: a track that starts late is padded with silence in
    front, and what precedes time 0 (codec priming) is dropped. Resampling is soxr's high
    quality, which keeps onsets in place. Raises UserError naming the file when it is
    unreadable, has no audio track, or its audio data is corrupt or cut short.
    """
    if isinstance(sample_rate, bool) or not isinstance(sample_rate, int | np.integer):
        raise ValueError(f"sample_rate must be an int, got {sample_rate!r}")
    if not 1000 <= sample_rate <= 192000:
        raise ValueError(f"sample_rate must be in [1000, 192000] Hz, got {sample_rate}")
    p = _check_path(path)
    with _open(p) as container:
        if not container.streams.audio:
            raise NoAudioError(f"{p}: has no audio track")
        stream = container.streams.audio[0]
        native = int(stream.codec_context.sample_rate)
        origin = time_origin(container)
        expected_s = (
            float(stream.duration * stream.time_base) if stream.duration is not None else None
        )
        chunks: list[np.ndarray] = []
        start_s: float | None = None
        converter = None
        for frame in container.decode(stream):
            if start_s is None:
                start_s = float(frame.time) - origin if frame.time is not None else 0.0
            if frame.format.name == "fltp":
                block = frame.to_ndarray()
            else:
                # Same rate and layout, so FFmpeg's converter only changes the sample format
                # and adds no delay.
                if converter is None:
                    converter = av.AudioResampler(
                        format="fltp", layout=frame.layout, rate=frame.sample_rate
                    )
                block = np.concatenate(
                    [f.to_ndarray() for f in converter.resample(frame)]
                    or [np.zeros((len(frame.layout.channels), 0), np.float32)],
                    axis=1,
                )
            chunks.append(block.mean(axis=0, keepdims=True) if mono else block)
        if not chunks:
            raise UserError(f"{p}: the audio track holds no decodable sound (truncated?)")
    x = np.concatenate(chunks, axis=1).astype(np.float32)
    got_s = x.shape[1] / native
    if expected_s is not None and got_s < 0.98 * expected_s - 0.1:
        raise UserError(
            f"{p}: truncated: decoded {got_s:.2f} s of audio of the {expected_s:.2f} s in its "
            "header"
        )
    lead = int(round((start_s or 0.0) * native))
    if lead > 0:
        x = np.concatenate([np.zeros((x.shape[0], lead), np.float32), x], axis=1)
    elif lead < 0:
        x = x[:, -lead:]
    if native != sample_rate:
        x = librosa.resample(x, orig_sr=native, target_sr=sample_rate, res_type="soxr_hq", axis=1)
    x = np.ascontiguousarray(x.T, dtype=np.float32)
    return (x[:, 0] if mono else x), int(sample_rate)


__all__ = ["VideoInfo", "iter_frames", "probe", "read_audio"]
