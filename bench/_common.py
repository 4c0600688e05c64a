"""Helpers shared by the benchmark scripts (run as ``python bench/bench_*.py``, so this
folder is on ``sys.path``)."""

from __future__ import annotations

import io
import platform

import numpy as np


def cpu_name() -> str:
    """The CPU model, for the figures' machine line."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def h264_round_trip(frames: list[np.ndarray], fps: int = 25, crf: int = 23) -> list[np.ndarray]:
    """BGR frames encoded with libx264 in memory and decoded again, so that a benchmark sees
    a broadcast's compression artefacts rather than the renderer's clean pixels."""
    import av

    buf = io.BytesIO()
    with av.open(buf, "w", format="mp4") as container:
        stream = container.add_stream("libx264", rate=fps)
        stream.width, stream.height = frames[0].shape[1], frames[0].shape[0]
        stream.pix_fmt = "yuv420p"
        stream.options = {"preset": "veryfast", "crf": str(crf)}
        for i, frame in enumerate(frames):
            vf = av.VideoFrame.from_ndarray(frame, format="bgr24")
            vf.pts = i
            for packet in stream.encode(vf):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    buf.seek(0)
    with av.open(buf) as container:
        return [f.to_ndarray(format="bgr24") for f in container.decode(video=0)]
