"""Cutaway shots (crowd, close-up, graphic), replay furniture and dissolves."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from courtnav.synth.scenes import (
    KINDS,
    REPLAY_WIPE_CUT,
    CutawayRenderer,
    dissolve,
    replay_badge,
    replay_wipe,
)
from courtnav.synth.styles import STYLES, get_style

W, H = 640, 360  # the smallest supported size keeps shot builds cheap
FPS = 25.0


@pytest.fixture(scope="module")
def renderer() -> CutawayRenderer:
    return CutawayRenderer(get_style("olympic_blue"), W, H, seed=11)


def _grey(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(np.float64)


def _mad(a: np.ndarray, b: np.ndarray) -> float:
    """Mean absolute difference in 8-bit levels."""
    return float(np.mean(np.abs(a.astype(np.int16) - b.astype(np.int16))))


@pytest.mark.parametrize("kind", KINDS)
def test_render_is_deterministic_across_renderers_and_cache(kind: str) -> None:
    style = get_style("clay")
    a = CutawayRenderer(style, W, H, seed=5)
    b = CutawayRenderer(style, W, H, seed=5)
    first = a.render(kind, 1.3, 42)
    assert np.array_equal(first, b.render(kind, 1.3, 42))
    # Evict the shot from the cache with other shots, then render it again.
    for other in range(10):
        a.render(kind, 0.5, 1000 + other)
    assert np.array_equal(first, a.render(kind, 1.3, 42))
    # The broadcast seed matters too.
    c = CutawayRenderer(style, W, H, seed=6)
    assert _mad(first, c.render(kind, 1.3, 42)) > 3.0


@pytest.mark.parametrize("size", [(640, 360), (1280, 720), (1920, 1080), (800, 600)])
@pytest.mark.parametrize("kind", KINDS)
def test_sizes(kind: str, size: tuple[int, int]) -> None:
    w, h = size
    img = CutawayRenderer(get_style("green_hard"), w, h, seed=0).render(kind, 2.0, 3)
    assert img.shape == (h, w, 3)
    assert img.dtype == np.uint8
    assert img.flags["C_CONTIGUOUS"]


@pytest.mark.parametrize("size", [(639, 360), (1280, 359), (1921, 1080), (1920, 1081)])
def test_out_of_range_sizes_raise(size: tuple[int, int]) -> None:
    with pytest.raises(ValueError, match="width x height"):
        CutawayRenderer(get_style("clay"), *size, seed=0)


@pytest.mark.parametrize("kind", KINDS)
def test_shot_seeds_give_different_images(renderer: CutawayRenderer, kind: str) -> None:
    frames = [renderer.render(kind, 2.0, s) for s in range(4)]
    for i in range(len(frames)):
        for j in range(i + 1, len(frames)):
            assert _mad(frames[i], frames[j]) > 8.0, (kind, i, j)


@pytest.mark.parametrize("kind", KINDS)
def test_frames_change_slowly_within_a_shot(renderer: CutawayRenderer, kind: str) -> None:
    t0 = 2.0  # graphics have finished animating in by now
    a, b = renderer.render(kind, t0, 7), renderer.render(kind, t0 + 1 / FPS, 7)
    later = renderer.render(kind, t0 + 1.0, 7)
    step = _mad(a, b)
    assert step < 6.0, f"{kind}: consecutive frames jump by {step:.1f} levels"
    moved = np.any(a != later, axis=2).mean()
    assert moved > 0.02, f"{kind}: only {moved:.1%} of the pixels change in a second"
    # Low-pass the frames as the matchplay filter does: the layout must stay put.
    blur = [cv2.GaussianBlur(cv2.resize(_grey(x), (64, 36)), (0, 0), 1.5) for x in (a, later)]
    assert np.mean(np.abs(blur[0] - blur[1])) < 12.0


def test_graphic_animates_in_and_out() -> None:
    r = CutawayRenderer(get_style("olympic_blue"), W, H, seed=2)
    dur = 5.0
    start, mid, end = (r.render("graphic", t, 9, shot_duration=dur) for t in (0.0, 2.5, dur))
    half_in = r.render("graphic", 0.15, 9, shot_duration=dur)
    settled = r.render("graphic", 1.6, 9, shot_duration=dur)
    # At the cut and at the end the panel is off screen: only the background shows.
    assert _mad(start, end) < 0.5 * _mad(start, mid)
    # Part way in it is neither; once in, it holds still but for the background.
    assert _mad(half_in, start) > 2.0 and _mad(half_in, mid) > 2.0
    assert _mad(settled, mid) < 2.0
    # Without a duration the graphic stays up.
    assert np.array_equal(mid, r.render("graphic", 2.5, 9))


@pytest.mark.parametrize("kind", KINDS)
def test_mean_colour_and_texture_vary_across_shots(kind: str) -> None:
    """A filter must not find cutaways by one mean colour: per-shot means spread out, and no
    frame is a flat field."""
    r = CutawayRenderer(get_style("olympic_blue"), W, H, seed=1)
    frames = [r.render(kind, 1.5, 100 + s) for s in range(8)]
    means = np.array([f.reshape(-1, 3).mean(axis=0) for f in frames])  # (8, 3) BGR
    assert means.std(axis=0).max() > 6.0, f"{kind}: mean colours {means.round(1)}"
    assert np.ptp(means.mean(axis=1)) > 12.0  # brightness differs between shots too
    for f in frames:
        assert _grey(f).std() > 12.0


@pytest.mark.parametrize("style_name", sorted(STYLES))
def test_every_style_renders(style_name: str) -> None:
    r = CutawayRenderer(get_style(style_name), W, H, seed=0)
    for kind in KINDS:
        assert r.render(kind, 0.8, 1).shape == (H, W, 3)


def test_bad_kind_lists_the_kinds(renderer: CutawayRenderer) -> None:
    with pytest.raises(ValueError, match="crowd.*closeup.*graphic"):
        renderer.render("matchplay", 0.0, 0)


@pytest.mark.parametrize(
    ("t", "shot_seed", "duration", "match"),
    [
        (-0.1, 0, None, "t_in_shot"),
        (float("nan"), 0, None, "t_in_shot"),
        (0.0, -1, None, "shot_seed"),
        (0.0, 1.5, None, "shot_seed"),
        (0.0, 0, 0.0, "shot_duration"),
        (0.0, 0, float("inf"), "shot_duration"),
    ],
)
def test_bad_render_arguments_raise(renderer, t, shot_seed, duration, match) -> None:
    with pytest.raises(ValueError, match=match):
        renderer.render("crowd", t, shot_seed, shot_duration=duration)


def test_bad_style_and_seed_raise() -> None:
    with pytest.raises(ValueError, match="style"):
        CutawayRenderer("clay", W, H, seed=0)
    with pytest.raises(ValueError, match="seed"):
        CutawayRenderer(get_style("clay"), W, H, seed=-3)


# --------------------------------------------------------------------------------------------
# Replay furniture and dissolves


def _random_frame(seed: int, w: int = W, h: int = H) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)


@pytest.mark.parametrize("size", [(640, 360), (1920, 1080)])
def test_replay_wipe_sweeps_and_covers_at_the_cut(size: tuple[int, int]) -> None:
    w, h = size
    a, b = _random_frame(1, w, h), _random_frame(2, w, h)
    # Off screen at both ends.
    assert np.array_equal(replay_wipe(a, 0.0), a)
    assert np.array_equal(replay_wipe(a, 1.0), a)
    # At the cut the band hides the frame completely: what lies under it does not matter.
    assert np.array_equal(replay_wipe(a, REPLAY_WIPE_CUT), replay_wipe(b, REPLAY_WIPE_CUT))
    # The band enters from the left and leaves to the right.
    early, late = replay_wipe(a, 0.2), replay_wipe(a, 0.8)
    changed_early = np.any(early != a, axis=2).mean(axis=0)  # (W,) per column
    changed_late = np.any(late != a, axis=2).mean(axis=0)
    assert changed_early[: w // 10].mean() > 0.5 and changed_early[-w // 10 :].mean() < 0.05
    assert changed_late[-w // 10 :].mean() > 0.5 and changed_late[: w // 10].mean() < 0.05
    assert replay_wipe(a, 0.3, style=get_style("clay")).shape == a.shape


def test_replay_badge_is_small_and_top_right() -> None:
    a = _random_frame(3)
    out = replay_badge(a)
    changed = np.any(out != a, axis=2)
    assert 0.002 < changed.mean() < 0.05
    ys, xs = np.nonzero(changed)
    assert ys.max() < H // 4 and xs.min() > W // 2
    assert np.array_equal(out, replay_badge(a))
    assert not np.array_equal(replay_badge(a, style=get_style("clay")), out)


@pytest.mark.parametrize(
    "call",
    [
        lambda: replay_wipe(np.zeros((H, W), np.uint8), 0.5),
        lambda: replay_wipe(np.zeros((H, W, 3), np.float32), 0.5),
        lambda: replay_wipe(np.zeros((H, W, 3), np.uint8), 1.5),
        lambda: replay_wipe(np.zeros((H, W, 3), np.uint8), float("nan")),
        lambda: replay_badge(np.zeros((H, W, 4), np.uint8)),
        lambda: dissolve(np.zeros((H, W, 3), np.uint8), np.zeros((H, W + 1, 3), np.uint8), 0.5),
        lambda: dissolve(np.zeros((H, W, 3), np.uint8), np.zeros((H, W, 3), np.uint8), -0.1),
    ],
)
def test_furniture_rejects_bad_input(call) -> None:
    with pytest.raises(ValueError):
        call()


def test_dissolve_endpoints_are_the_inputs() -> None:
    a, b = _random_frame(4), _random_frame(5)
    assert np.array_equal(dissolve(a, b, 0.0), a)
    assert np.array_equal(dissolve(a, b, 1.0), b)
    mid = dissolve(a, b, 0.5).astype(np.float64)
    assert np.allclose(mid, (a.astype(np.float64) + b) / 2, atol=1.0)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    alpha=st.floats(0.0, 1.0),
    h=st.integers(1, 9),
    w=st.integers(1, 9),
)
def test_dissolve_stays_between_its_inputs(seed: int, alpha: float, h: int, w: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    b = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    out = dissolve(a, b, alpha).astype(np.int16)
    lo, hi = np.minimum(a, b).astype(np.int16), np.maximum(a, b).astype(np.int16)
    assert np.all(out >= lo - 1) and np.all(out <= hi + 1)
    expected = (1 - alpha) * a.astype(np.float64) + alpha * b
    assert np.max(np.abs(out - expected)) <= 1.0


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_speed_at_720p_on_one_core(kind: str) -> None:
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        r = CutawayRenderer(get_style("olympic_blue"), 1280, 720, seed=0)
        r.render(kind, 0.0, 1)  # build the shot's static layers
        n = 100
        t0 = time.perf_counter()
        for i in range(1, n + 1):
            r.render(kind, i / FPS, 1, shot_duration=10.0)
        fps = n / (time.perf_counter() - t0)
    finally:
        cv2.setNumThreads(threads)
    assert fps >= 60.0, f"{kind}: {fps:.0f} frames/s"
