"""Learning windows: shapes, pre/post content, edge padding and masks, gaps, the episode split,
and the normaliser."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from courtnav.data import DatasetWriter, SourceInfo, load_dataset, update_review
from courtnav.data.windows import (
    Normalizer,
    WindowConfig,
    WindowNormalizer,
    WindowSet,
    make_windows,
    split_by_episode,
)

FPS = 25.0
LENGTHS = (40, 12, 50, 30)


def ball_uv(k: int, j: np.ndarray) -> np.ndarray:
    """Ball pixel at step j of episode k: linear in j, so interpolation recovers it exactly."""
    return np.column_stack([600.0 + 10.0 * j + 100.0 * k, 200.0 + 5.0 * j])


def chair_uv(k: int, j: np.ndarray) -> np.ndarray:
    return np.column_stack([640.0 + 3.0 * j - 20.0 * k, 650.0 - 1.0 * j])


def chair_xy(k: int, j: np.ndarray) -> np.ndarray:
    return np.column_stack([0.1 * j + k, -12.0 + 0.05 * j])


def video_tables(
    video_id: str,
    lengths: tuple[int, ...],
    ball_gaps: dict[int, list[int]] | None = None,
    fn=None,
) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """One video's tracks, episodes and frames, episodes separated by 5-frame breaks.

    ``ball_gaps`` {episode: [steps]} hides the ball there (garbage pixels, not visible);
    ``fn(k, j) -> (ball (L, 2), chair_uv (L, 2), chair_xy (L, 2))`` overrides the content.
    """
    starts = np.cumsum([0, *[n + 5 for n in lengths[:-1]]]) + 3
    n_frames = int(starts[-1] + lengths[-1] + 3)
    ball = np.full((n_frames, 2), np.nan)
    chair = np.full((n_frames, 2), np.nan)
    court = np.full((n_frames, 2), np.nan)
    visible = np.zeros(n_frames, dtype=bool)
    episodes, frames = [], []
    for k, (start, n) in enumerate(zip(starts, lengths, strict=True)):
        j = np.arange(n)
        rows = start + j
        if fn is None:
            b, c, x = ball_uv(k, j), chair_uv(k, j), chair_xy(k, j)
        else:
            b, c, x = fn(k, j)
        ball[rows], chair[rows], court[rows], visible[rows] = b, c, x, True
        for g in (ball_gaps or {}).get(k, []):
            ball[start + g], visible[start + g] = (9999.0, -9999.0), False
        eid = f"{video_id}:{k:04d}"
        episodes.append(
            {
                "episode_id": eid,
                "video_id": video_id,
                "start_frame": int(start),
                "end_frame": int(start + n - 1),
                "t_start": start / FPS,
                "t_end": (start + n - 1) / FPS,
                "far_hit_t": start / FPS,
                "near_hit_t": (start + n - 1) / FPS,
                "status": "auto",
                "flags": "",
            }
        )
        frames.append(pd.DataFrame({"episode_id": eid, "frame": rows.astype(np.int64)}))
    t = np.arange(n_frames) / FPS
    tracks = pd.DataFrame(
        {
            "video_id": pd.Series([video_id] * n_frames, dtype="str"),
            "frame": np.arange(n_frames, dtype=np.int64),
            "t": t,
            "matchplay": np.ones(n_frames, dtype=bool),
            "H": pd.Series([None] * n_frames, dtype=object),
            "ball_u": ball[:, 0],
            "ball_v": ball[:, 1],
            "ball_visible": visible,
            "player_u": chair[:, 0],
            "player_v": chair[:, 1],
            "player_x": court[:, 0],
            "player_y": court[:, 1],
            "hit": np.zeros(n_frames, dtype=bool),
        }
    )
    fr = pd.concat(frames, ignore_index=True)
    r = fr["frame"].to_numpy()
    frames_df = pd.DataFrame(
        {
            "episode_id": pd.Series(fr["episode_id"], dtype="str"),
            "frame": r,
            "t": t[r],
            "ball_u": ball[r, 0],
            "ball_v": ball[r, 1],
            "ball_visible": visible[r],
            "player_u": chair[r, 0],
            "player_v": chair[r, 1],
            "player_x": court[r, 0],
            "player_y": court[r, 1],
            "H": pd.Series([None] * len(r), dtype=object),
            "ball_uc": ball[r, 0],
            "ball_vc": ball[r, 1],
            "player_uc": chair[r, 0],
            "player_vc": chair[r, 1],
        }
    )
    return tracks, pd.DataFrame(episodes), frames_df


def build_dataset(
    root: Path,
    lengths: tuple[int, ...] = LENGTHS,
    ball_gaps: dict[int, list[int]] | None = None,
    videos: tuple[str, ...] = ("v",),
    fn=None,
) -> Path:
    """A finalised dataset of hand-made episodes (same episodes in every video)."""
    writer = DatasetWriter(root)
    for vid in videos:
        tracks, episodes, frames = video_tables(vid, lengths, ball_gaps, fn)
        source = SourceInfo(vid, f"{vid}.mp4", "0" * 64, FPS, 1280, 720, len(tracks), 1000)
        writer.write_video(vid, source, tracks, episodes, frames)
    writer.finalise()
    return root


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    return build_dataset(tmp_path_factory.mktemp("win") / "ds", ball_gaps={2: [10, 11, 12]})


def episode_rows(w: WindowSet, k: int, video: str = "v") -> np.ndarray:
    return np.flatnonzero(w.episode_id == f"{video}:{k:04d}")


# --- shapes and content ----------------------------------------------------------------------


@pytest.mark.parametrize("condition", ["pre", "post"])
@pytest.mark.parametrize("action", ["image", "task"])
def test_window_shapes(dataset, condition, action):
    w = make_windows(load_dataset(dataset), WindowConfig(condition, action))
    n = sum(L - 1 for L in LENGTHS)  # every frame but each episode's last
    assert len(w) == n
    assert w.ball.shape == (n, 32, 2) and w.ball_mask.shape == (n, 32)
    assert w.chair.shape == (n, 2)
    assert w.target.shape == (n, 18, 2) and w.target_mask.shape == (n, 18)
    assert w.episode_id.shape == w.frame.shape == (n,)
    assert w.fps == FPS
    assert np.isfinite(w.ball).all() and np.isfinite(w.target).all()
    assert w.episodes == [f"v:{k:04d}" for k in range(len(LENGTHS))]
    np.testing.assert_array_equal(w.canonical_H, load_dataset(dataset).canonical_H)


def test_pre_window_ends_now_and_pads_the_start_with_the_first_value(dataset):
    w = make_windows(load_dataset(dataset), WindowConfig("pre", "image"))
    k, L = 0, LENGTHS[0]
    rows = episode_rows(w, k)
    truth = ball_uv(k, np.arange(L))
    for j in (0, 5, 31, 38):
        ball, mask = w.ball[rows[j]], w.ball_mask[rows[j]]
        steps = np.arange(j - 31, j + 1)
        np.testing.assert_allclose(ball, truth[np.clip(steps, 0, None)])
        np.testing.assert_array_equal(mask, steps >= 0)
        np.testing.assert_allclose(ball[-1], truth[j])  # the window ends at now
        np.testing.assert_allclose(w.chair[rows[j]], chair_uv(k, np.array([j]))[0])


def test_post_window_starts_now_and_pads_the_end_with_the_last_value(dataset):
    w = make_windows(load_dataset(dataset), WindowConfig("post", "image"))
    k, L = 3, LENGTHS[3]
    rows = episode_rows(w, k)
    truth = ball_uv(k, np.arange(L))
    for j in (0, 1, L - 20, L - 2):
        ball, mask = w.ball[rows[j]], w.ball_mask[rows[j]]
        steps = np.arange(j, j + 32)
        np.testing.assert_allclose(ball, truth[np.clip(steps, None, L - 1)])
        np.testing.assert_array_equal(mask, steps < L)
        np.testing.assert_allclose(ball[0], truth[j])


@pytest.mark.parametrize(("action", "truth_fn"), [("image", chair_uv), ("task", chair_xy)])
def test_target_is_the_next_18_chair_positions_padded_at_the_end(dataset, action, truth_fn):
    w = make_windows(load_dataset(dataset), WindowConfig("post", action))
    k, L = 1, LENGTHS[1]  # a 12-frame episode: every target runs past its end
    rows = episode_rows(w, k)
    truth = truth_fn(k, np.arange(L))
    assert len(rows) == L - 1
    for j in range(L - 1):
        steps = np.arange(j + 1, j + 19)
        np.testing.assert_allclose(w.target[rows[j]], truth[np.clip(steps, None, L - 1)])
        np.testing.assert_array_equal(w.target_mask[rows[j]], steps < L)
        # The condition is in image space for both actions.
        np.testing.assert_allclose(w.chair[rows[j]], chair_uv(k, np.array([j]))[0])
    assert w.frame[rows].tolist() == list(range(w.frame[rows[0]], w.frame[rows[0]] + L - 1))


def test_missing_ball_samples_are_interpolated_and_masked(dataset):
    w = make_windows(load_dataset(dataset), WindowConfig("post", "image"))
    k = 2  # steps 10-12 hidden, with garbage pixels
    row = episode_rows(w, k)[5]  # the window covering steps 5..36
    steps = np.arange(5, 37)
    np.testing.assert_allclose(w.ball[row], ball_uv(k, steps))  # linear: exact
    np.testing.assert_array_equal(w.ball_mask[row], ~np.isin(steps, [10, 11, 12]))


def test_episode_without_any_ball_gives_no_windows(tmp_path):
    root = build_dataset(tmp_path / "ds", lengths=(20, 15), ball_gaps={0: list(range(20))})
    w = make_windows(load_dataset(root), WindowConfig())
    assert w.episodes == ["v:0001"] and len(w) == 14
    root = build_dataset(tmp_path / "none", lengths=(20,), ball_gaps={0: list(range(20))})
    with pytest.raises(ValueError, match="no windows"):
        make_windows(load_dataset(root), WindowConfig())


def test_semi_mode_leaves_rejected_episodes_out(tmp_path):
    root = build_dataset(tmp_path / "ds")
    episodes = load_dataset(root).episodes["episode_id"]
    update_review(root, episodes, reject=["v:0002"])
    w = make_windows(load_dataset(root, mode="semi"), WindowConfig())
    assert w.episodes == ["v:0000", "v:0001", "v:0003"]
    assert len(make_windows(load_dataset(root), WindowConfig()).episodes) == 4


@pytest.mark.parametrize(
    "kwargs",
    [
        {"condition": "during"},
        {"action": "world"},
        {"n_ball": 0},
        {"n_chair": 2.5},
        {"n_ball": True},
    ],
)
def test_bad_window_config_raises(kwargs):
    with pytest.raises(ValueError):
        WindowConfig(**kwargs)


def test_window_config_round_trip_and_bad_window_set():
    cfg = WindowConfig("pre", "task", 16, 9)
    assert WindowConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="unknown"):
        WindowConfig.from_dict({"condition": "pre", "horizon": 3})
    good = dict(
        config=WindowConfig(),
        ball=np.zeros((3, 32, 2)),
        ball_mask=np.ones((3, 32), bool),
        chair=np.zeros((3, 2)),
        target=np.zeros((3, 18, 2)),
        target_mask=np.ones((3, 18), bool),
        episode_id=np.array(["a", "a", "b"]),
        frame=np.arange(3),
        fps=25.0,
        canonical_P=np.eye(3, 4),
    )
    assert len(WindowSet(**good)) == 3
    for name, value in [
        ("ball", np.zeros((3, 31, 2))),
        ("chair", np.zeros((2, 2))),
        ("target", np.full((3, 18, 2), np.nan)),
        ("fps", 0.0),
    ]:
        with pytest.raises(ValueError, match=name):
            WindowSet(**{**good, name: value})


# --- split -----------------------------------------------------------------------------------


@settings(max_examples=25, deadline=None)
@given(n_episodes=st.integers(3, 40), seed=st.integers(0, 2**32 - 1))
def test_split_never_shares_an_episode(n_episodes, seed):
    n = n_episodes * 4
    w = WindowSet(
        config=WindowConfig(n_ball=2, n_chair=2),
        ball=np.zeros((n, 2, 2)),
        ball_mask=np.ones((n, 2), bool),
        chair=np.zeros((n, 2)),
        target=np.zeros((n, 2, 2)),
        target_mask=np.ones((n, 2), bool),
        episode_id=np.repeat([f"e{i}" for i in range(n_episodes)], 4),
        frame=np.tile(np.arange(4), n_episodes),
        fps=25.0,
        canonical_P=np.eye(3, 4),
    )
    train, val, test = split_by_episode(w, seed=seed)
    sets = [set(s.episodes) for s in (train, val, test)]
    assert not (sets[0] & sets[1] or sets[0] & sets[2] or sets[1] & sets[2])
    assert set().union(*sets) == set(w.episodes)
    assert len(train) + len(val) + len(test) == n
    assert all(len(s) >= 1 for s in sets)  # three or more episodes: none is empty
    for s in (train, val, test):  # whole episodes, every frame of each
        assert all((s.episode_id == e).sum() == 4 for e in s.episodes)
    again = split_by_episode(w, seed=seed)
    assert [a.episodes for a in again] == [s.episodes for s in (train, val, test)]


def test_split_fractions_and_seed(dataset):
    w = make_windows(
        load_dataset(build_dataset(dataset.parent / "six", lengths=(20,) * 20)), WindowConfig()
    )
    train, val, test = split_by_episode(w, (0.5, 0.25, 0.25), seed=1)
    assert [len(s.episodes) for s in (train, val, test)] == [10, 5, 5]
    other = split_by_episode(w, (0.5, 0.25, 0.25), seed=2)
    assert other[0].episodes != train.episodes
    for bad in [(0.5, 0.5, 0.5), (1.2, -0.1, -0.1), (0.5, 0.5)]:
        with pytest.raises(ValueError, match="fractions"):
            split_by_episode(w, bad)


# --- normaliser ------------------------------------------------------------------------------

coords = hnp.arrays(
    np.float64,
    hnp.array_shapes(min_dims=1, max_dims=3, min_side=1, max_side=6).map(lambda s: (*s, 2)),
    elements=st.floats(-1e4, 1e4),
)


@settings(max_examples=60, deadline=None)
@given(x=coords)
def test_normalizer_round_trip(x):
    n = Normalizer.fit(x)
    y = n.transform(x)
    assert y.shape == x.shape
    assert (y >= -1 - 1e-9).all() and (y <= 1 + 1e-9).all()
    np.testing.assert_allclose(n.inverse(y), x, atol=1e-9 * (1 + np.abs(x).max()))
    again = Normalizer.from_dict(n.to_dict())
    np.testing.assert_array_equal(again.transform(x), y)


def test_normalizer_maps_min_max_to_the_unit_interval_and_handles_constants():
    x = np.array([[0.0, 5.0], [10.0, 5.0], [4.0, 5.0]])
    n = Normalizer.fit(x)
    np.testing.assert_allclose(n.transform(x)[:, 0], [-1.0, 1.0, -0.2])
    np.testing.assert_allclose(n.transform(x)[:, 1], 0.0)  # constant: centred, not 0/0
    with pytest.raises(ValueError, match="shape"):
        n.transform(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="NaN"):
        Normalizer.fit(np.array([[np.nan, 1.0]]))
    with pytest.raises(ValueError, match="low < high"):
        Normalizer(np.array([1.0, 0.0]), np.array([0.0, 1.0]))


def test_window_normalizer_fits_the_training_split_and_round_trips(dataset):
    w = make_windows(load_dataset(dataset), WindowConfig("post", "task"))
    train, _, _ = split_by_episode(w, seed=0)
    wn = WindowNormalizer.fit(train)
    np.testing.assert_allclose(wn.target.low, train.target.reshape(-1, 2).min(axis=0))
    np.testing.assert_allclose(wn.ball.high, train.ball.reshape(-1, 2).max(axis=0))
    back = WindowNormalizer.from_dict(wn.to_dict())
    np.testing.assert_array_equal(back.chair.transform(w.chair), wn.chair.transform(w.chair))
