"""Probing, streaming and reading sound from small videos written here with PyAV."""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np
import pytest

from courtnav.errors import UserError
from courtnav.extract.media import VideoInfo, iter_frames, probe, read_audio

FPS = 10
N_FRAMES = 30
SIZE = (64, 48)
RATE = 48000
CLICK_S = 1.0


def write_video(
    path: Path, audio: bool = True, faststart: bool = False, n_frames: int = N_FRAMES
) -> Path:
    """A grey ramp video (frame i has level 8 i) with, optionally, quiet stereo noise and one
    loud click at CLICK_S in AAC."""
    options = {"movflags": "+faststart"} if faststart else {}
    w, h = SIZE
    with av.open(str(path), "w", options=options) as container:
        video = container.add_stream("libx264", rate=FPS)
        video.width, video.height, video.pix_fmt = w, h, "yuv420p"
        sound = container.add_stream("aac", rate=RATE, layout="stereo") if audio else None
        for i in range(n_frames):
            frame = av.VideoFrame.from_ndarray(np.full((h, w, 3), 8 * i, np.uint8), format="bgr24")
            frame.pts = i
            for packet in video.encode(frame):
                container.mux(packet)
        for packet in video.encode():
            container.mux(packet)
        if sound is not None:
            rng = np.random.default_rng(0)
            x = (0.01 * rng.standard_normal((2, int(n_frames / FPS * RATE)))).astype(np.float32)
            k = int(CLICK_S * RATE)
            x[:, k : k + 48] = 0.8
            for pos in range(0, x.shape[1], 1024):
                block = np.ascontiguousarray(x[:, pos : pos + 1024])
                frame = av.AudioFrame.from_ndarray(block, format="fltp", layout="stereo")
                frame.sample_rate, frame.pts = RATE, pos
                for packet in sound.encode(frame):
                    container.mux(packet)
            for packet in sound.encode():
                container.mux(packet)
    return path


@pytest.fixture(scope="module")
def videos(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("media")
    out = {
        "av": write_video(root / "with_audio.mp4"),
        "fast": write_video(root / "faststart.mp4", faststart=True),
        "mute": write_video(root / "no_audio.mp4", audio=False),
    }
    text = root / "notes.mp4"
    text.write_text("this is not a video\n" * 50)
    out["text"] = text
    (root / "empty.mp4").write_bytes(b"")
    out["empty"] = root / "empty.mp4"
    for key in ("av", "fast"):
        data = out[key].read_bytes()
        cut = root / f"truncated_{key}.mp4"
        cut.write_bytes(data[: len(data) // 2])
        out[f"cut_{key}"] = cut
    return out


def test_probe_reads_size_rate_length_and_sound(videos):
    info = probe(videos["av"])
    assert isinstance(info, VideoInfo)
    assert (info.width, info.height) == SIZE
    assert info.fps == pytest.approx(FPS)
    assert info.n_frames == N_FRAMES
    assert info.duration_s == pytest.approx(N_FRAMES / FPS, abs=0.01)
    assert info.has_audio and info.sample_rate == RATE
    mute = probe(videos["mute"])
    assert not mute.has_audio and mute.sample_rate is None


@pytest.mark.parametrize("step", [1, 3, 7])
def test_iter_frames_streams_every_step(videos, step):
    frames = list(iter_frames(videos["av"], step=step))
    assert [f[0] for f in frames] == list(range(0, N_FRAMES, step))
    for index, t, bgr in frames:
        assert t == pytest.approx(index / FPS, abs=1e-6)
        assert bgr.shape == (SIZE[1], SIZE[0], 3) and bgr.dtype == np.uint8
        # H.264 at this size keeps flat grey levels within a few codes.
        assert abs(float(bgr.mean()) - 8 * index) < 4


def test_iter_frames_is_lazy(videos):
    it = iter_frames(videos["av"])
    index, t, _ = next(it)
    assert (index, t) == (0, 0.0)
    it.close()


@pytest.mark.parametrize("key", ["av", "fast"])
@pytest.mark.parametrize(("rate", "mono"), [(22050, True), (48000, True), (16000, False)])
def test_read_audio_keeps_time_zero(videos, key, rate, mono):
    x, sr = read_audio(videos[key], sample_rate=rate, mono=mono)
    assert sr == rate and x.dtype == np.float32
    assert x.ndim == (1 if mono else 2)
    if not mono:
        assert x.shape[1] == 2
    # AAC adds priming samples in front: the click must still land at CLICK_S on the
    # video's clock, and the track must last as long as the video.
    envelope = np.abs(x if mono else x.mean(axis=1))
    assert np.argmax(envelope) / sr == pytest.approx(CLICK_S, abs=0.002)
    assert len(x) / sr == pytest.approx(N_FRAMES / FPS, abs=0.05)


def test_no_audio_track_is_a_user_error_naming_the_file(videos):
    with pytest.raises(UserError, match=r"no_audio\.mp4.*no audio track"):
        read_audio(videos["mute"])


@pytest.mark.parametrize("key", ["text", "empty", "cut_av", "cut_fast"])
@pytest.mark.parametrize("reader", ["probe", "frames", "audio"])
def test_bad_files_are_user_errors_naming_the_file(videos, key, reader):
    path = videos[key]
    with pytest.raises(UserError, match=path.name.replace(".", r"\.")):
        if reader == "probe":
            probe(path)
        elif reader == "frames":
            list(iter_frames(path))
        else:
            read_audio(path)


def test_truncated_file_says_truncated(videos):
    # The faststart copy keeps its header, so the cut shows only where the data ends.
    with pytest.raises(UserError, match="truncated"):
        probe(videos["cut_fast"])
    with pytest.raises(UserError, match="truncated"):
        list(iter_frames(videos["cut_fast"]))


@pytest.mark.parametrize("reader", [probe, read_audio, lambda p: list(iter_frames(p))])
def test_missing_path_and_directory(tmp_path, reader):
    with pytest.raises(UserError, match="no such file"):
        reader(tmp_path / "absent.mp4")
    with pytest.raises(UserError, match="not a file"):
        reader(tmp_path)


@pytest.mark.parametrize("step", [0, -1, 1.5, True])
def test_bad_step(videos, step):
    with pytest.raises(ValueError, match="step"):
        list(iter_frames(videos["av"], step=step))


@pytest.mark.parametrize("rate", [0, 500, 22050.0, 10**6])
def test_bad_sample_rate(videos, rate):
    with pytest.raises(ValueError, match="sample_rate"):
        read_audio(videos["av"], sample_rate=rate)


@pytest.mark.real
def test_real_clip_probe_and_audio(real):
    clip = real / "tennis" / "clips" / "atp_artlabss_3.mp4"
    info = probe(clip)
    assert (info.width, info.height, info.fps) == (1920, 1080, 30.0)
    assert info.has_audio and info.sample_rate == 48000
    x, sr = read_audio(clip)
    assert len(x) / sr == pytest.approx(info.duration_s, abs=0.1)
    first = next(iter_frames(clip))
    # This clip's video starts one frame after its sound: the first frame is at 1/30 s.
    assert first[1] == pytest.approx(1 / 30, abs=1e-3)
