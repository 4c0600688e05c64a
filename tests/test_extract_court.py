"""Tests of the court stage: line pixels, full detection, refinement, tracking, rejection.

Most tests draw their own court (exact ITF lines through a known ``Camera`` with lens
distortion, on a textured surface, with distractors) so they are fast and independent of the
renderer; a few use the broadcast renderer of ``courtnav.synth`` and the real clips.
"""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from courtnav.errors import UserError
from courtnav.extract.court import (
    FAILURE_REASONS,
    CourtConfig,
    CourtFit,
    CourtTracker,
    _heatmap_peaks,
    court_line_pixels,
    detect_court,
    detect_court_verbose,
    draw_court,
    load_keypoint_model,
    refine_court,
)
from courtnav.geometry import (
    COURT_LINES,
    KEYPOINT_NAMES,
    KEYPOINTS,
    LINE_WIDTHS,
    Camera,
    look_at,
)

GROUND = np.column_stack([KEYPOINTS, np.zeros(len(KEYPOINTS))])


# --- a court drawn through a known camera ----------------------------------------------------


def _camera(pan_deg: float = 0.0, zoom: float = 1.0, k1: float = -0.02) -> Camera:
    """A broadcast camera 22 m behind the near baseline, 10 m up, panned and zoomed."""
    centre = np.array([0.05, -11.885 - 22.0, 10.0])
    target = np.array([0.0, -2.0, 0.0])
    d = target - centre
    a = math.radians(pan_deg)
    d[:2] = [d[0] * math.cos(a) - d[1] * math.sin(a), d[0] * math.sin(a) + d[1] * math.cos(a)]
    return look_at(centre, centre + d, 34.0 / zoom, 1280, 720, k1=k1)


def draw_court_image(camera: Camera, seed: int = 0, distractors: bool = True) -> np.ndarray:
    """A broadcast-like frame of ``camera``: blue court, green surround, white ITF lines bent
    by the camera's k1, a dark stand, white 'shirts', a logo-like scribble and sensor noise."""
    rng = np.random.default_rng(seed)
    ss = 2  # supersampling, then area-averaged: thin far lines stay smooth
    w, h = camera.width, camera.height
    img = np.empty((h * ss, w * ss, 3), np.uint8)
    img[:] = (60, 50, 45)  # stands / background

    def poly(points_xy: np.ndarray) -> np.ndarray:
        uv = camera.project(np.column_stack([points_xy, np.zeros(len(points_xy))]), behind="nan")
        uv = uv[np.isfinite(uv).all(1)]
        return np.rint(((uv + 0.5) * ss - 0.5) * 16).astype(np.int32)

    def rect(x0: float, x1: float, y0: float, y1: float, n: int = 60) -> np.ndarray:
        t = np.linspace(0.0, 1.0, n)
        edges = [
            np.column_stack([x0 + (x1 - x0) * t, np.full(n, y0)]),
            np.column_stack([np.full(n, x1), y0 + (y1 - y0) * t]),
            np.column_stack([x1 - (x1 - x0) * t, np.full(n, y1)]),
            np.column_stack([np.full(n, x0), y1 - (y1 - y0) * t]),
        ]
        return np.vstack(edges)

    cv2.fillPoly(img, [poly(rect(-9, 9, -18, 18))], (90, 140, 70), cv2.LINE_AA, 4)
    cv2.fillPoly(img, [poly(rect(-5.485, 5.485, -11.885, 11.885))], (150, 110, 76), cv2.LINE_AA, 4)
    for name, (a, b) in COURT_LINES.items():
        half = LINE_WIDTHS[name] / 2
        if a[0] == b[0]:  # along the court
            r = rect(a[0] - half, a[0] + half, min(a[1], b[1]) - half, max(a[1], b[1]) + half)
        else:
            r = rect(min(a[0], b[0]) - half, max(a[0], b[0]) + half, a[1] - half, a[1] + half)
        cv2.fillPoly(img, [poly(r)], (240, 240, 240), cv2.LINE_AA, 4)
    if distractors:
        # White "shirts" on court, a logo-like scribble in the surround, boards at the back.
        for x, y in [(1.5, -13.0), (-2.0, 12.5)]:
            cv2.fillPoly(img, [poly(rect(x - 0.35, x + 0.35, y - 0.35, y + 0.35, 8))], (235,) * 3)
        for k in range(6):
            x = 6.3 + 0.25 * k
            cv2.fillPoly(img, [poly(rect(x, x + 0.06, -3.0, -1.5, 8))], (230,) * 3)
        cv2.fillPoly(img, [poly(rect(-9, 9, 17.0, 18.0))], (40, 40, 170), cv2.LINE_AA, 4)
    img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
    noise = rng.normal(0.0, 2.5, img.shape)
    return np.clip(img + noise, 0, 255).astype(np.uint8)


def truth_keypoints(camera: Camera) -> np.ndarray:
    return camera.project(GROUND)


def keypoint_errors(fit: CourtFit, camera: Camera) -> np.ndarray:
    gt = truth_keypoints(camera)
    inside = (gt[:, 0] >= 0) & (gt[:, 0] <= camera.width - 1)
    inside &= (gt[:, 1] >= 0) & (gt[:, 1] <= camera.height - 1)
    return np.linalg.norm(fit.keypoints - gt, axis=1)[inside]


@pytest.fixture(scope="module")
def frame() -> tuple[np.ndarray, Camera]:
    cam = _camera()
    return draw_court_image(cam), cam


@pytest.fixture(scope="module")
def fitted(frame) -> CourtFit:
    fit = detect_court(frame[0])
    assert fit is not None
    return fit


# --- configuration and input checks ----------------------------------------------------------


@pytest.mark.parametrize(
    "field, value",
    [
        ("ridge_threshold", 0.0),
        ("ridge_tau_px", -1.0),
        ("inlier_px", math.nan),
        ("min_support", 0.0),
        ("min_support", 1.5),
        ("work_width", 100),
        ("max_lines", 1),
        ("min_model_lines", 3),
        ("k1_prior", 0.5),
        ("retry_interval", 0),
        ("track_search_px", 1.0),
    ],
)
def test_config_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        CourtConfig(**{field: value})


@pytest.mark.parametrize(
    "image",
    [
        np.zeros((720, 1280), np.uint8),
        np.zeros((720, 1280, 4), np.uint8),
        np.zeros((720, 1280, 3), np.float32),
        np.zeros((40, 60, 3), np.uint8),
    ],
)
def test_detect_rejects_bad_images(image):
    with pytest.raises(ValueError, match="bgr"):
        detect_court(image)


def test_tracker_needs_increasing_frames(frame):
    tracker = CourtTracker()
    tracker.update(5, frame[0])
    with pytest.raises(ValueError, match="frame_index"):
        tracker.update(5, frame[0])


# --- line pixels -----------------------------------------------------------------------------


def test_line_pixels_keep_thin_lines_not_wide_blobs():
    img = np.full((200, 300), 80, np.uint8)
    cv2.line(img, (20, 50), (280, 60), 230, 2)  # thin, nearly horizontal
    cv2.line(img, (150, 80), (180, 195), 230, 3)  # thin, steep
    img[120:180, 20:100] = 230  # a wide bright block (a shirt, a board)
    pix = court_line_pixels(img, 4, 10.0)
    on_block = (pix.u >= 24) & (pix.u <= 96) & (pix.v >= 124) & (pix.v <= 176)
    assert not on_block.any()
    horizontal = np.abs(pix.theta - math.pi / 2) < math.radians(10)
    steep_normal = math.atan2(-30, 115) % math.pi  # normal of the steep line's direction
    steep = np.abs(np.remainder(pix.theta - steep_normal + math.pi / 2, math.pi) - math.pi / 2)
    assert horizontal.sum() > 200 and (steep < math.radians(10)).sum() > 80
    across, along = pix.masks(300, 200)
    assert across[55, 150] or across[54, 150] or across[56, 150]
    assert along.shape == (200, 300)


# --- full detection --------------------------------------------------------------------------


def test_detect_drawn_court_subpixel(frame, fitted):
    img, cam = frame
    err = keypoint_errors(fitted, cam)
    assert len(err) >= 10
    assert np.median(err) < 0.5 and err.max() < 1.5
    assert fitted.method == "full" and fitted.keypoints.shape == (14, 2)
    assert abs(fitted.k1 - cam.k1) < 0.005
    assert fitted.score > 0.8 and fitted.rms_px < 0.6 and fitted.lines_seen >= 8


def test_detect_recovers_the_camera(frame, fitted):
    _, cam = frame
    assert fitted.camera is not None
    assert np.linalg.norm(fitted.camera.centre - cam.centre) < 0.3
    # An airborne ball projects where the true camera sees it: what the transfer step needs.
    air = np.array([[1.0, 5.0, 2.0], [-3.0, -8.0, 1.0], [0.0, 10.0, 3.0]])
    assert np.abs(fitted.camera.project(air) - cam.project(air)).max() < 1.5


def test_keypoints_are_the_distorted_projection(fitted):
    # keypoints, H and k1 agree: undistorting the keypoints lands them on H's projection.
    from courtnav.geometry import apply_homography, undistort

    pin = undistort(fitted.keypoints, fitted.k1, 1280, 720)
    assert np.allclose(pin, apply_homography(fitted.H, KEYPOINTS), atol=1e-6)


@pytest.mark.parametrize("k1", [0.0, -0.035])
def test_detect_other_lens_and_view(k1):
    cam = _camera(pan_deg=4.0, zoom=1.25, k1=k1)
    fit = detect_court(draw_court_image(cam, seed=3))
    assert fit is not None
    assert np.median(keypoint_errors(fit, cam)) < 0.6
    assert abs(fit.k1 - k1) < 0.006


@pytest.mark.parametrize(
    "make",
    [
        lambda img: np.full_like(img, 128),  # a blank graphic
        lambda img: np.random.default_rng(0).integers(0, 256, img.shape, dtype=np.uint8),
        lambda img: img[::-1].copy(),  # upside down: a court no broadcast camera sees
        lambda img: cv2.resize(img[250:430, 500:820], (1280, 720)),  # a close-up
    ],
    ids=["blank", "noise", "flipped", "closeup"],
)
def test_no_court_gives_none_with_a_reason(frame, make):
    fit, reason = detect_court_verbose(make(frame[0]))
    assert fit is None
    assert reason in FAILURE_REASONS


def test_refine_from_a_perturbed_h(frame, fitted):
    img, cam = frame
    T = np.array([[1.0, 0.0, 2.5], [0.0, 1.0, -1.5], [0.0, 0.0, 1.0]])
    fit, reason = refine_court(img, T @ fitted.H, fitted.k1)
    assert reason == "accepted" and fit is not None
    assert np.median(keypoint_errors(fit, cam)) < 0.5


def test_refine_rejects_a_wrong_h(frame, fitted):
    # Shifted by a whole line spacing: the projected model no longer sits on the lines.
    T = np.array([[1.0, 0.0, 60.0], [0.0, 1.0, 25.0], [0.0, 0.0, 1.0]])
    fit, reason = refine_court(frame[0], T @ fitted.H, fitted.k1)
    assert fit is None and reason in FAILURE_REASONS


@settings(max_examples=30, deadline=None)
@given(
    st.floats(-5.4, 5.4),
    st.floats(-11.8, 11.8),
)
def test_fit_court_image_round_trip(fitted, x, y):
    uv = fitted.to_image(np.array([[x, y]]))
    assert np.allclose(fitted.to_court(uv), [[x, y]], atol=1e-6)


def test_draw_court_marks_the_lines(frame, fitted):
    img = frame[0]
    out = draw_court(img, fitted, truth=truth_keypoints(frame[1]))
    assert out.shape == img.shape and out.dtype == np.uint8
    assert (out != img).any(axis=2).sum() > 2000
    assert (img == frame[0]).all()  # the input is untouched


# --- tracking --------------------------------------------------------------------------------


def test_tracker_carries_tracks_and_searches_only_when_needed(frame):
    cams = [_camera(pan_deg=0.08 * i) for i in range(6)]
    frames = [draw_court_image(c, seed=i) for i, c in enumerate(cams)]
    tracker = CourtTracker()
    fits = [tracker.update(i, f) for i, f in enumerate(frames)]
    # The same frame again: nothing moved, the fit is carried forward unchanged.
    carried = tracker.update(6, frames[-1])
    assert carried is not None and carried.method == "carried"
    assert np.array_equal(carried.H, fits[-1].H)
    # A cut to something that is no court: no fit, and the reason is counted.
    blank = np.full_like(frames[0], 90)
    assert tracker.update(7, blank) is None
    assert tracker.update(8, blank) is None  # waits for a cut or the retry interval
    back = tracker.update(9, frames[2])

    assert all(f is not None for f in fits)
    assert [f.method for f in fits] == ["full"] + ["tracked"] * 5
    for fit, cam in zip(fits, cams, strict=True):
        assert np.median(keypoint_errors(fit, cam)) < 0.6
        assert fit.camera is not None
        assert np.linalg.norm(fit.camera.centre - cam.centre) < 0.3
    assert back is not None and back.method == "full"
    assert np.median(keypoint_errors(back, cams[2])) < 0.6
    s = tracker.stats
    assert (s.frames, s.fitted, s.full, s.tracked, s.carried) == (10, 8, 2, 5, 1)
    assert s.full_searches == 3 and s.cuts == 2
    assert sum(s.failures.values()) == 2 and s.failures["waiting"] == 1
    assert s.as_dict()["failures"] == dict(s.failures)


def test_tracker_follows_a_fast_pan():
    # 1.2 degrees between frames moves the far lines ~50 px: beyond the profile search, so
    # the tracker registers the frames first (phase correlation) instead of searching anew.
    cams = [_camera(pan_deg=1.2 * i) for i in range(3)]
    tracker = CourtTracker()
    fits = [tracker.update(i, draw_court_image(c, seed=i)) for i, c in enumerate(cams)]
    assert all(f is not None for f in fits)
    for fit, cam in zip(fits, cams, strict=True):
        assert np.median(keypoint_errors(fit, cam)) < 0.6
    assert tracker.stats.full_searches == 1


# --- a user's keypoint network --------------------------------------------------------------


def test_heatmap_peaks_subpixel_and_threshold():
    vv, uu = np.mgrid[0:60, 0:80]
    maps = np.stack(
        [
            0.9 * np.exp(-((uu - 30.3) ** 2 + (vv - 20.6) ** 2) / 8.0),
            0.3 * np.exp(-((uu - 10) ** 2 + (vv - 10) ** 2) / 8.0),  # too weak: no keypoint
        ]
    )
    peaks, height = _heatmap_peaks(maps, threshold=0.5)
    assert np.allclose(peaks[0], [30.3, 20.6], atol=0.1)
    assert np.isnan(peaks[1]).all() and height[1] == pytest.approx(0.3, abs=0.01)


@pytest.fixture(scope="module")
def keypoint_weights(tmp_path_factory):
    torch = pytest.importorskip("torch")
    from safetensors.torch import save_file

    from courtnav.extract.court import _build_keypoint_net

    folder = tmp_path_factory.mktemp("kp")
    state = _build_keypoint_net(15).state_dict()
    torch.save(state, folder / "model.pt")
    torch.save({"state_dict": {f"module.{k}": v for k, v in state.items()}}, folder / "wrapped.pt")
    save_file(state, str(folder / "model.safetensors"))
    bad = dict(state)
    bad["conv3.block.0.weight"] = bad["conv3.block.0.weight"][:, :5]
    torch.save(bad, folder / "wrong_shape.pt")
    (folder / "notes.txt").write_text("not a model")
    torch.save({"conv1.weight": torch.zeros(3)}, folder / "other_net.pt")
    return folder


@pytest.mark.parametrize("name", ["model.pt", "wrapped.pt", "model.safetensors"])
def test_load_keypoint_model(keypoint_weights, name):
    model = load_keypoint_model(keypoint_weights / name)
    assert model.path.endswith(name)
    n_params = sum(p.numel() for p in model.net.parameters())
    assert n_params > 10_000_000


@pytest.mark.parametrize("name", ["wrong_shape.pt", "notes.txt", "other_net.pt", "missing.pt"])
def test_load_keypoint_model_rejects_wrong_files(keypoint_weights, name):
    with pytest.raises(UserError, match=name):
        load_keypoint_model(keypoint_weights / name)


class _StubNetwork:
    """Stands in for a keypoint network: gives a fixed placement (court -> seen pixels)."""

    def __init__(self, H):
        self.H = H

    def placement(self, bgr):
        return self.H


def test_detect_with_a_keypoint_network(frame, fitted):
    img, cam = frame
    from courtnav.geometry import fit_homography

    good = fit_homography(KEYPOINTS, truth_keypoints(cam) + 1.5)
    fit = detect_court(img, keypoint_model=_StubNetwork(good))
    assert fit is not None and np.median(keypoint_errors(fit, cam)) < 0.5
    # A network that is wrong does not spoil the search: the line candidates still win.
    wrong = np.array([[1.0, 0.0, 80.0], [0.0, 1.0, 40.0], [0.0, 0.0, 1.0]]) @ good
    fit = detect_court(img, keypoint_model=_StubNetwork(wrong))
    assert fit is not None and np.median(keypoint_errors(fit, cam)) < 0.5


@pytest.mark.slow
def test_keypoint_model_predicts_in_frame_pixels(keypoint_weights, frame):
    model = load_keypoint_model(keypoint_weights / "model.pt", threshold=0.01)
    uv, height = model.predict(frame[0])
    assert uv.shape == (14, 2) and height.shape == (14,)
    ok = np.isfinite(uv).all(1)
    assert ok.any()
    assert ((uv[ok] >= -0.5) & (uv[ok] <= [1279.5, 719.5])).all()


# --- the broadcast renderer ------------------------------------------------------------------


def _render(style: str, seed: int, frames: int = 1):
    render = pytest.importorskip("courtnav.synth.render")
    director = pytest.importorskip("courtnav.synth.director")
    rally = pytest.importorskip("courtnav.synth.rally")
    writer = pytest.importorskip("courtnav.synth.writer")
    script = rally.generate_match(12.0, 25.0, seed)
    plan = director.plan_broadcast(script, 1280, 720, seed + 7919)
    mp = np.nonzero(plan.scene == "matchplay")[0]
    start = int(mp[len(mp) // 3])
    renderer = render.MatchplayRenderer(style, 1280, 720, seed)
    out = []
    for f in range(start, start + frames):
        cam = plan.main_cameras[f]
        out.append((renderer.render(cam, writer.state_at(script, f / plan.fps)).image, cam))
    return out


@pytest.mark.parametrize("style", ["olympic_blue", pytest.param("clay", marks=pytest.mark.slow)])
def test_detect_on_rendered_broadcast_frame(style):
    ((img, cam),) = _render(style, seed=2)
    fit = detect_court(img)
    assert fit is not None
    assert np.median(keypoint_errors(fit, cam)) < 2.0
    assert abs(fit.k1 - cam.k1) < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("style", ["olympic_blue", "green_hard", "clay", "indoor_grey"])
def test_tracker_on_rendered_sequence(style):
    frames = _render(style, seed=3, frames=25)
    tracker = CourtTracker()
    errors = []
    for i, (img, cam) in enumerate(frames):
        fit = tracker.update(i, img)
        assert fit is not None, tracker.last_reason
        errors.extend(keypoint_errors(fit, cam))
    assert np.median(errors) <= 2.0
    assert tracker.stats.full_searches == 1


@pytest.mark.parametrize("kind", ["crowd", "closeup", "graphic"])
def test_cutaways_have_no_court(kind):
    scenes = pytest.importorskip("courtnav.synth.scenes")
    styles = pytest.importorskip("courtnav.synth.styles")
    renderer = scenes.CutawayRenderer(styles.get_style("green_hard"), 1280, 720, 4)
    img = renderer.render(kind, 1.0, 7)
    fit, reason = detect_court_verbose(img)
    assert fit is None and reason in FAILURE_REASONS


# --- real broadcast footage ------------------------------------------------------------------


def _real_frames(real):
    labels = json.loads((real / "tennis" / "court_labels.json").read_text())
    return labels["frames"]


@pytest.mark.real
def test_real_clips_first_frames(real):
    av = pytest.importorskip("av")
    labels = _real_frames(real)
    assert len(labels) == 7
    medians = {}
    for entry in labels:
        with av.open(str(real / entry["clip"])) as container:
            img = next(container.decode(video=0)).to_ndarray(format="bgr24")
        assert entry["frame_index"] == 0
        truth = np.array([entry["keypoints"][n] for n in KEYPOINT_NAMES])
        fit = detect_court(img)
        assert fit is not None, entry["clip"]
        medians[entry["clip"]] = float(np.median(np.linalg.norm(fit.keypoints - truth, axis=1)))
        # The recovered camera stands where the labels' own pinhole check puts it.
        pos = np.array(entry["net_point_check"]["camera_position_m"])
        assert np.linalg.norm(fit.camera.centre - pos) < 1.0, entry["clip"]
    assert max(medians.values()) <= 3.0, medians


@pytest.mark.real
@pytest.mark.slow
def test_real_clip_tracked_to_the_end(real):
    av = pytest.importorskip("av")
    tracker = CourtTracker()
    with av.open(str(real / "tennis" / "clips" / "atp_artlabss_5.mp4")) as container:
        for i, frame in enumerate(container.decode(video=0)):
            img = frame.to_ndarray(format="bgr24")
            fit = tracker.update(i, img)
            assert fit is not None, (i, tracker.last_reason)
    # The last tracked fit agrees with a fresh full search on the last frame.
    fresh = detect_court(img)
    assert fresh is not None
    assert np.median(np.linalg.norm(fit.keypoints - fresh.keypoints, axis=1)) < 0.5
    assert tracker.stats.full_searches == 1
