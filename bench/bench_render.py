"""Frames per second of the broadcast matchplay renderer on one core.

Renders a rally-like sequence (ball in flight, both players moving and swinging, the camera
panning slowly so every frame remaps the background) at 1280x720 by default, times several
runs after a warm-up, and prints the median with the machine it ran on. Run with::

    OMP_NUM_THREADS=1 python bench/bench_render.py [--width 1280 --height 720 --frames 150]

cv2 is set to one thread here, so the figure is for a single core.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2
import numpy as np

from _common import cpu_name
from courtnav.geometry import broadcast_camera, look_at
from courtnav.synth.render import FrameState, MatchplayRenderer


def _states(n: int, fps: float) -> list[FrameState]:
    states = []
    for k in range(n):
        t = k / fps
        phase = (t % 1.2) / 1.2  # one shot every 1.2 s
        y = -11.0 + 22.0 * phase if int(t / 1.2) % 2 == 0 else 11.0 - 22.0 * phase
        vy = 22.0 / 1.2 * (1 if int(t / 1.2) % 2 == 0 else -1)
        z = 1.0 + 2.5 * math.sin(math.pi * phase)
        states.append(
            FrameState(
                t=t,
                ball_position=np.array([2.0 * math.sin(t), y, z]),
                ball_velocity=np.array(
                    [2.0 * math.cos(t), vy, 2.5 * math.pi / 1.2 * math.cos(math.pi * phase)]
                ),
                players=np.array(
                    [
                        [3.0 * math.sin(0.7 * t), -12.5 + 0.5 * math.cos(t), math.pi / 2, 1.0, 0.0],
                        [-3.0 * math.sin(0.6 * t), 12.8, -math.pi / 2, 1.0, 0.0],
                    ]
                ),
                swing=np.array([phase, (phase + 0.5) % 1.0]),
                handedness=np.array([1.0, -1.0]),
                score_text=f"6-4 2-1 {15 * (k // 50 % 4)}-15",
                server=0,
            )
        )
    return states


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--style", default="olympic_blue")
    parser.add_argument("--static", action="store_true", help="camera does not move")
    args = parser.parse_args()
    cv2.setNumThreads(1)

    fps = 25.0
    renderer = MatchplayRenderer(args.style, args.width, args.height, seed=1, fps=fps)
    base = broadcast_camera(args.width, args.height, k1=-0.02)
    centre = base.centre
    cameras = []
    for k in range(args.frames):
        pan = 0.0 if args.static else 1.5 * math.sin(2 * math.pi * k / args.frames)
        target = (pan, -4.0, 0.0)
        cameras.append(look_at(centre, target, base.hfov_deg, args.width, args.height, k1=-0.02))
    states = _states(args.frames, fps)

    t0 = time.perf_counter()
    renderer.render(cameras[0], states[0])  # builds the arena textures and reference view
    setup = time.perf_counter() - t0
    rates, cpu_rates = [], []
    for _ in range(args.runs):
        t0, c0 = time.perf_counter(), time.process_time()
        for cam, st in zip(cameras, states, strict=True):
            renderer.render(cam, st)
        rates.append(args.frames / (time.perf_counter() - t0))
        cpu_rates.append(args.frames / (time.process_time() - c0))
    machine = f"{cpu_name()}, {os.cpu_count()} logical CPUs"
    runtime = f"{platform.python_implementation()} {platform.python_version()}"
    print(f"machine: {machine}, {runtime}, OpenCV {cv2.__version__} (1 thread)")
    camera = "static" if args.static else "panning"
    print(f"{args.width}x{args.height} style={args.style} camera={camera}")
    print(f"first frame (textures + reference view): {setup:.2f} s")
    print(f"runs (fps): {', '.join(f'{r:.1f}' for r in rates)}")
    median = statistics.median(rates)
    print(f"median: {median:.1f} frames/s ({1000 / median:.2f} ms/frame), best {max(rates):.1f}")
    # On a shared machine the wall clock includes time other processes held the core.
    print(f"median by CPU time of this process: {statistics.median(cpu_rates):.1f} frames/s")
    if hasattr(os, "getloadavg"):
        print(f"load average (1 min): {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
