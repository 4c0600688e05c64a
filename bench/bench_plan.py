"""Planning latency on one CPU thread: the diffusion planner eager vs ONNX Runtime, and ACT.

Builds the planners with their default parameters (or ``--down-dims`` for the U-Net) for
the default window (32 ball steps, 18 chair steps), fitted for a few steps on synthetic
windows (latency does not depend on what the weights learnt), then times:

- **one plan**: ``policy.plan(ball (32, 2), chair (2,))`` end to end (input checks,
  normalisation, noise, 10 DDIM steps, back to pixels), eager PyTorch with
  ``torch.set_num_threads(1)`` and through :class:`courtnav.policy.export.OnnxPlanner` with
  ``intra_op_num_threads=1``; ACT's eager plan for comparison;
- **batched**: plans per second for a batch of ``--batch`` windows in one call, same threads.

Each run plans ``--plans`` windows one after another and gives its p50 and p99; a figure is
the median over ``--runs`` runs. Run with::

    python bench/bench_plan.py [--plans 300 --runs 5 --batch 256 --down-dims 32,64]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import torch

from _common import cpu_name
from courtnav.data.windows import WindowConfig, WindowSet
from courtnav.policy import TrainConfig, make_policy
from courtnav.policy.export import export_diffusion

# A plausible canonical camera: court metres -> 1280x720 pixels.
CANONICAL_P = np.array(
    [[1100.0, 0.0, 640.0, 0.0], [0.0, -260.0, 380.0, 4400.0], [0.0, 0.06, 0.0, 1.0]]
)


def synthetic_windows(n: int, seed: int, config: WindowConfig) -> WindowSet:
    """Ball lines across the image and chairs near the bottom heading for the ball's end."""
    rng = np.random.default_rng(seed)
    nb, nc = config.n_ball, config.n_chair
    start = np.column_stack([rng.uniform(300, 980, n), rng.uniform(150, 300, n)])
    velocity = np.column_stack([rng.uniform(-8, 8, n), rng.uniform(5, 12, n)])
    ball = start[:, None] + velocity[:, None] * np.arange(nb)[None, :, None]
    chair = np.column_stack([rng.uniform(300, 980, n), rng.uniform(550, 650, n)])
    goal = np.column_stack([ball[:, -1, 0], np.full(n, 600.0)])
    frac = (np.arange(1, nc + 1) / nc)[None, :, None]
    target = chair[:, None] + (goal - chair)[:, None] * frac
    return WindowSet(
        config=config,
        ball=ball,
        ball_mask=np.ones((n, nb), bool),
        chair=chair,
        target=target,
        target_mask=np.ones((n, nc), bool),
        episode_id=np.array([f"e{i}" for i in range(n)]),
        frame=np.arange(n),
        fps=25.0,
        canonical_P=CANONICAL_P,
    )


def latency_ms(fn: Callable[[int], object], plans: int, runs: int) -> tuple[float, ...]:
    """Median over ``runs`` of the p50 and p99 of ``plans`` calls ``fn(i)``, in ms, by the
    wall clock and by the calling thread's CPU time: ``(wall p50, wall p99, cpu p50, cpu
    p99)``. On a shared machine the wall clock includes time the thread waited for a core;
    the CPU time is what the plan costs on a core of its own."""
    for i in range(20):  # warm-up: allocations, onnxruntime's first-run setup
        fn(i)
    figures: list[list[float]] = [[], [], [], []]
    for _ in range(runs):
        wall, cpu = np.empty(plans), np.empty(plans)
        for i in range(plans):
            w0, c0 = time.perf_counter(), time.thread_time()
            fn(i)
            cpu[i] = time.thread_time() - c0
            wall[i] = time.perf_counter() - w0
        for k, (times, q) in enumerate(((wall, 50), (wall, 99), (cpu, 50), (cpu, 99))):
            figures[k].append(float(np.percentile(times, q)) * 1e3)
    return tuple(statistics.median(f) for f in figures)


def throughput(fn: Callable[[], object], batch: int, runs: int) -> tuple[float, float]:
    """Median plans per second of ``runs`` calls of ``fn`` planning ``batch`` windows, by
    the wall clock and by the thread's CPU time."""
    fn()
    wall, cpu = [], []
    for _ in range(runs):
        w0, c0 = time.perf_counter(), time.thread_time()
        fn()
        cpu.append(batch / (time.thread_time() - c0))
        wall.append(batch / (time.perf_counter() - w0))
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plans", type=int, default=300, help="plans timed per run")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--down-dims", default="32,64", help="U-Net channels per level")
    parser.add_argument("--no-act", action="store_true", help="skip the ACT figures")
    args = parser.parse_args()
    torch.set_num_threads(1)

    config = WindowConfig()
    train = synthetic_windows(512, 0, config)
    queries = synthetic_windows(max(args.plans, args.batch), 1, config)
    budget = TrainConfig(steps=5, batch_size=64)
    dims = tuple(int(d) for d in args.down_dims.split(","))
    diffusion = make_policy("diffusion", config, seed=0, train=budget, down_dims=dims)
    diffusion.fit(train)
    onnx = export_diffusion(diffusion, threads=1)
    ball, chair = queries.ball, queries.chair
    n = len(ball)

    def row(name: str, figures: tuple[float, ...]) -> str:
        return f"| {name} | " + " | ".join(f"{x:.2f}" for x in figures) + " |"

    steps = diffusion.params.num_inference_steps
    print(f"CPU: {cpu_name()} (1 thread); load average {os.getloadavg()[0]:.1f}")
    print(
        f"diffusion: U-Net {dims}, {diffusion.n_parameters} parameters (with EMA copy), "
        f"{steps} DDIM steps, horizon {diffusion.horizon}"
    )
    print(f"{args.runs} runs x {args.plans} plans; figures are medians over runs\n")
    print(
        "| one plan | wall p50 ms | wall p99 ms | CPU p50 ms | CPU p99 ms |\n"
        "| --- | --- | --- | --- | --- |"
    )
    eager = latency_ms(lambda i: diffusion.plan(ball[i % n], chair[i % n]), args.plans, args.runs)
    print(row("diffusion, eager PyTorch", eager))
    ort_ms = latency_ms(lambda i: onnx.plan(ball[i % n], chair[i % n]), args.plans, args.runs)
    print(row("diffusion, ONNX Runtime + numpy DDIM", ort_ms))
    if not args.no_act:
        act = make_policy("act", config, seed=0, train=budget)
        act.fit(train)
        act_ms = latency_ms(lambda i: act.plan(ball[i % n], chair[i % n]), args.plans, args.runs)
        print(row("ACT, eager PyTorch", act_ms))
    print(
        f"\neager / ONNX p50 ratio: {eager[0] / ort_ms[0]:.2f} (wall), "
        f"{eager[2] / ort_ms[2]:.2f} (CPU)\n"
    )

    b = args.batch
    print(f"| batch of {b} | plans/s (wall) | plans/s (CPU) |\n| --- | --- | --- |")
    batched = [
        ("diffusion, eager PyTorch", diffusion.plan),
        ("diffusion, ONNX Runtime + numpy DDIM", onnx.plan),
    ]
    if not args.no_act:
        batched.append(("ACT, eager PyTorch", act.plan))
    for name, plan in batched:
        wall, cpu = throughput(lambda plan=plan: plan(ball[:b], chair[:b]), b, args.runs)
        print(f"| {name} | {wall:.0f} | {cpu:.0f} |")


if __name__ == "__main__":
    main()
