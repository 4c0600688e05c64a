"""Episode cutting: sides of hits, where episodes start and end, flags, canonical pixels."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from courtnav.extract.episodes import (
    EPISODE_COLUMNS,
    FRAME_COLUMNS,
    EpisodeConfig,
    attribute_side,
    cut_episodes,
    ground_projection,
    hit_rows,
    stack_homographies,
)
from courtnav.geometry import Camera, apply_homography, broadcast_camera, look_at

FPS = 25.0
CAM = broadcast_camera(1280, 720)
CANONICAL_H = CAM.P[:, [0, 1, 3]]

# A rally: far hit, near return, far hit, near return (times in s, ball position in m).
RALLY = [
    (0.4, (1.0, 11.5, 1.0)),
    (1.6, (-1.0, -11.5, 0.8)),
    (2.8, (0.5, 11.0, 1.2)),
    (4.0, (2.0, -11.0, 0.9)),
]


def ball_path(hits, t: np.ndarray, apex: float = 1.5) -> np.ndarray:
    """(N, 3): straight between hits on the ground plan, a parabola of height ``apex`` up."""
    times = np.array([h[0] for h in hits])
    points = np.array([h[1] for h in hits], dtype=float)
    out = np.empty((len(t), 3))
    for i, ti in enumerate(t):
        k = np.searchsorted(times, ti, side="right") - 1
        if k < 0 or k >= len(times) - 1:
            out[i] = points[0] if k < 0 else points[-1]
            continue
        s = (ti - times[k]) / (times[k + 1] - times[k])
        out[i] = (1 - s) * points[k] + s * points[k + 1]
        out[i, 2] += 4.0 * apex * s * (1 - s)
    return out


def synthetic_tracks(
    hits=RALLY,
    n_frames: int = 125,
    video_id: str = "v1",
    cameras: list[Camera] | None = None,
) -> tuple[pd.DataFrame, np.ndarray, np.ndarray]:
    """Tracks of one video whose ball follows ``hits``; returns (tracks, ball (N, 3), player
    court xy (N, 2)). ``cameras`` gives each frame's camera (default: the canonical one)."""
    t = np.arange(n_frames) / FPS
    X = ball_path(hits, t)
    player = np.column_stack([2.0 * np.sin(t), -12.5 + 0.5 * np.cos(t)])
    cams = cameras if cameras is not None else [CAM] * n_frames
    ball_uv = np.array([c.project(x) for c, x in zip(cams, X, strict=True)])
    player_uv = np.array([apply_homography(c.H, p) for c, p in zip(cams, player, strict=True)])
    tracks = pd.DataFrame(
        {
            "video_id": pd.Series([video_id] * n_frames, dtype="str"),
            "frame": np.arange(n_frames, dtype=np.int64),
            "t": t,
            "matchplay": np.ones(n_frames, dtype=bool),
            "H": [(c.H / c.H[2, 2]).reshape(-1).tolist() for c in cams],
            "ball_u": ball_uv[:, 0],
            "ball_v": ball_uv[:, 1],
            "ball_visible": np.ones(n_frames, dtype=bool),
            "player_u": player_uv[:, 0],
            "player_v": player_uv[:, 1],
            "player_x": player[:, 0],
            "player_y": player[:, 1],
            "hit": np.isin(np.arange(n_frames), [round(h[0] * FPS) for h in hits]),
        }
    )
    return tracks, X, player


def hit_times(hits=RALLY) -> np.ndarray:
    return np.array([h[0] for h in hits])


def flags_of(episodes: pd.DataFrame) -> list[set[str]]:
    return [set(f.split(",")) - {""} for f in episodes["flags"]]


# --- a clean rally ---------------------------------------------------------------------------


def test_episodes_start_at_far_hits_and_end_at_near_returns():
    tracks, _, _ = synthetic_tracks()
    episodes, frames = cut_episodes(tracks, hit_times(), CANONICAL_H)
    assert list(episodes.columns) == list(EPISODE_COLUMNS)
    assert list(frames.columns) == list(FRAME_COLUMNS)
    assert episodes["episode_id"].tolist() == ["v1:0000", "v1:0001"]
    assert episodes["start_frame"].tolist() == [10, 70]
    assert episodes["end_frame"].tolist() == [40, 100]
    np.testing.assert_allclose(episodes["far_hit_t"], [0.4, 2.8])
    np.testing.assert_allclose(episodes["near_hit_t"], [1.6, 4.0])
    np.testing.assert_allclose(episodes["t_start"], [0.4, 2.8])
    assert (episodes["status"] == "auto").all()
    assert (episodes["flags"] == "").all()
    # Every episode frame is there once, in order, with its tracks values.
    assert len(frames) == 31 + 31
    first = frames[frames["episode_id"] == "v1:0000"]
    assert first["frame"].tolist() == list(range(10, 41))
    np.testing.assert_array_equal(first["ball_u"], tracks["ball_u"].iloc[10:41])


def test_column_dtypes():
    tracks, _, _ = synthetic_tracks()
    episodes, frames = cut_episodes(tracks, hit_times(), CANONICAL_H)
    for df, columns in ((episodes, EPISODE_COLUMNS), (frames, FRAME_COLUMNS)):
        for name, kind in columns.items():
            dtype = df[name].dtype
            if kind == "str":
                assert pd.api.types.is_string_dtype(dtype), name
            elif kind == "H":
                assert all(len(h) == 9 for h in df[name]), name
            else:
                assert dtype == np.dtype(kind), name


def test_hit_times_between_frames_map_to_the_nearest():
    t = np.arange(10) / FPS
    rows = hit_rows(t, [0.0, 0.019, 0.021, 0.36, -0.03, 0.39, 0.5])
    assert rows.tolist() == [0, 0, 1, 9, 0, 9, -1]


# --- sides -----------------------------------------------------------------------------------


def test_airborne_ball_projects_further_from_the_camera():
    """The premise of the side rule: H^-1 of an airborne ball lands behind it (larger y)."""
    rng = np.random.default_rng(0)
    X = np.column_stack(
        [rng.uniform(-5, 5, 200), rng.uniform(-12, 12, 200), rng.uniform(0.0, 3.0, 200)]
    )
    ground = ground_projection(CAM.H, CAM.project(X))
    assert (ground[:, 1] >= X[:, 1] - 1e-9).all()


@pytest.mark.parametrize(
    ("position", "expected"),
    [
        ((0.0, 11.0, 1.0), "far"),  # far baseline rally ball
        ((3.0, 2.5, 2.5), "far"),  # far volley, high: projects well past the band
        ((0.0, -11.5, 2.8), "near"),  # near baseline, high (a serve)
        ((-3.0, -8.0, 1.2), "near"),
        ((0.0, -1.5, 1.5), "alternate"),  # near ball close to the net: projects to y > 0
    ],
)
def test_side_of_an_airborne_ball(position, expected):
    """Ground projection decides; in the band past the net the rally's alternation does."""
    uv = CAM.project(np.array(position))
    y = ground_projection(CAM.H, uv[None])[0, 1]
    if expected == "alternate":
        assert 0.0 < y < EpisodeConfig().net_band_m  # a plain sign test would say "far"
    # One hit at the position, alone (no neighbour) and after a far hit 1.2 s before.
    hits = [(0.4, (0.0, 11.0, 1.0)), (1.6, position)]
    tracks, _, _ = synthetic_tracks(hits, n_frames=60)
    alone = attribute_side(tracks, [1.6])
    in_rally = attribute_side(tracks, [0.4, 1.6])
    if expected == "alternate":
        assert alone == [""]
        assert in_rally == ["far", "near"]
    else:
        assert alone == [expected]
        assert in_rally[1] == expected


def test_sides_come_back_in_the_order_given():
    tracks, _, _ = synthetic_tracks()
    assert attribute_side(tracks, [4.0, 0.4, 2.8, 1.6]) == ["near", "far", "far", "near"]


def test_side_uses_a_nearby_frame_when_the_ball_is_unseen_at_the_hit():
    tracks, _, _ = synthetic_tracks()
    tracks.loc[9:11, ["ball_u", "ball_v"]] = np.nan
    tracks.loc[9:11, "ball_visible"] = False
    assert attribute_side(tracks, hit_times())[0] == "far"
    config = EpisodeConfig(side_window_frames=1)
    # Hit 0 unseen within one frame: it takes the side opposite to the next hit.
    assert attribute_side(tracks, hit_times(), config)[0] == "far"
    tracks.loc[5:20, ["ball_u", "ball_v"]] = np.nan
    config = EpisodeConfig(side_window_frames=3, max_rally_gap_s=1.0)
    assert attribute_side(tracks, hit_times(), config)[0] == ""


def test_hits_outside_the_video_have_no_side():
    tracks, _, _ = synthetic_tracks()
    assert attribute_side(tracks, [-1.0, 99.0]) == ["", ""]


# --- flags -----------------------------------------------------------------------------------


def test_missing_ball_and_player_are_flagged_where_they_happen():
    tracks, _, _ = synthetic_tracks()
    tracks.loc[15:24, ["ball_u", "ball_v"]] = np.nan  # 10 of 31 frames of episode 0
    tracks.loc[15:24, "ball_visible"] = False
    tracks.loc[72:81, ["player_u", "player_v"]] = np.nan  # 10 of 31 frames of episode 1
    episodes, _ = cut_episodes(tracks, hit_times(), CANONICAL_H)
    assert flags_of(episodes) == [{"missing_ball"}, {"missing_player"}]
    # Below the limit nothing is raised.
    loose = EpisodeConfig(max_missing_fraction=0.5)
    episodes, _ = cut_episodes(tracks, hit_times(), CANONICAL_H, loose)
    assert flags_of(episodes) == [set(), set()]


def test_invisible_ball_and_missing_homography_count_as_missing():
    tracks, _, _ = synthetic_tracks()
    tracks.loc[15:24, "ball_visible"] = False
    tracks.loc[72:81, "H"] = pd.Series([None] * 10, index=range(72, 82), dtype=object)
    episodes, frames = cut_episodes(tracks, hit_times(), CANONICAL_H)
    assert flags_of(episodes) == [{"missing_ball"}, {"missing_ball", "missing_player"}]
    no_h = frames[frames["frame"].between(72, 81)]
    assert no_h["H"].isna().all() and no_h["ball_uc"].isna().all()


@pytest.mark.parametrize(("column", "flag"), [("ball_u", "jump_ball"), ("player_u", "jump_player")])
def test_a_jump_is_flagged(column, flag):
    tracks, _, _ = synthetic_tracks()
    tracks.loc[80, column] += 300.0  # one frame of episode 1 far off
    episodes, _ = cut_episodes(tracks, hit_times(), CANONICAL_H)
    assert flags_of(episodes) == [set(), {flag}]


def test_no_return_when_the_next_hit_is_far_again():
    tracks, _, _ = synthetic_tracks()
    hits = hit_times()[[0, 2, 3]]  # the near return at 1.6 s went unheard
    episodes, _ = cut_episodes(tracks, hits, CANONICAL_H)
    assert episodes["start_frame"].tolist() == [10, 70]
    assert episodes["end_frame"].tolist() == [69, 100]  # just before the next far hit
    assert flags_of(episodes) == [{"no_return"}, set()]
    assert np.isnan(episodes["near_hit_t"].iloc[0])


def test_no_return_when_the_video_ends():
    tracks, _, _ = synthetic_tracks()
    episodes, _ = cut_episodes(tracks, hit_times()[:3], CANONICAL_H)
    assert episodes["end_frame"].tolist() == [40, 124]
    assert flags_of(episodes) == [set(), {"no_return"}]


def test_episodes_stop_before_a_non_matchplay_frame():
    tracks, _, _ = synthetic_tracks()
    tracks.loc[85:95, "matchplay"] = False  # a cutaway inside episode 1
    episodes, frames = cut_episodes(tracks, hit_times(), CANONICAL_H)
    assert episodes["end_frame"].tolist() == [40, 84]
    assert flags_of(episodes) == [set(), {"no_return"}]
    assert not frames["frame"].between(85, 95).any()


def test_a_far_hit_outside_matchplay_opens_no_episode():
    tracks, _, _ = synthetic_tracks()
    tracks.loc[65:75, "matchplay"] = False
    episodes, _ = cut_episodes(tracks, hit_times(), CANONICAL_H)
    assert episodes["start_frame"].tolist() == [10]


def test_short_and_long_episodes_are_flagged():
    tracks, _, _ = synthetic_tracks()
    episodes, _ = cut_episodes(tracks, hit_times(), CANONICAL_H, EpisodeConfig(min_frames=40))
    assert flags_of(episodes) == [{"short"}, {"short"}]
    episodes, _ = cut_episodes(tracks, hit_times(), CANONICAL_H, EpisodeConfig(max_frames=30))
    assert flags_of(episodes) == [{"long"}, {"long"}]
    assert episodes["end_frame"].tolist() == [40, 100]  # flagged, not cut


def test_no_hits_or_no_frames_give_empty_tables_with_the_columns():
    tracks, _, _ = synthetic_tracks()
    for tr, hits in ((tracks, []), (tracks.iloc[:0], hit_times())):
        episodes, frames = cut_episodes(tr, hits, CANONICAL_H)
        assert episodes.empty and frames.empty
        assert list(episodes.columns) == list(EPISODE_COLUMNS)
        assert list(frames.columns) == list(FRAME_COLUMNS)


# --- canonical view --------------------------------------------------------------------------


def test_canonical_pixels_equal_the_canonical_cameras_projection():
    """Frames seen by a camera panned and zoomed about the canonical one's centre map the
    airborne ball and the player exactly into the canonical view."""
    n = 125
    phase = np.arange(n) / n
    cameras = [
        look_at(
            CAM.centre,
            (4.0 * np.sin(6.0 * p), -4.0 + 6.0 * p, 0.0),
            hfov_deg=25.0 + 20.0 * p,
            width=1280,
            height=720,
        )
        for p in phase
    ]
    tracks, X, player = synthetic_tracks(cameras=cameras, n_frames=n)
    # The frame pixels really differ from the canonical ones.
    assert np.abs(tracks[["ball_u", "ball_v"]].to_numpy() - CAM.project(X)).max() > 100
    episodes, frames = cut_episodes(tracks, hit_times(), CANONICAL_H)
    assert len(episodes) == 2
    f = frames["frame"].to_numpy()
    np.testing.assert_allclose(
        frames[["ball_uc", "ball_vc"]].to_numpy(), CAM.project(X[f]), atol=1e-6
    )
    np.testing.assert_allclose(
        frames[["player_uc", "player_vc"]].to_numpy(),
        apply_homography(CAM.H, player[f]),
        atol=1e-6,
    )


# --- bad input -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        {"max_missing_fraction": 1.5},
        {"max_jump_px": 0.0},
        {"max_player_jump_px": float("nan")},
        {"min_frames": -1},
        {"min_frames": 20, "max_frames": 10},
        {"side_window_frames": 1.5},
        {"net_band_m": -1.0},
        {"max_rally_gap_s": float("inf")},
    ],
)
def test_bad_config_raises(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        EpisodeConfig(**kwargs)


def test_bad_tracks_and_hits_raise():
    tracks, _, _ = synthetic_tracks()
    with pytest.raises(ValueError, match="ball_visible"):
        cut_episodes(tracks.drop(columns="ball_visible"), hit_times(), CANONICAL_H)
    two = pd.concat([tracks, tracks.assign(video_id="v2")])
    with pytest.raises(ValueError, match="one video"):
        cut_episodes(two, hit_times(), CANONICAL_H)
    with pytest.raises(ValueError, match="more than once"):
        cut_episodes(pd.concat([tracks, tracks.iloc[:1]]), hit_times(), CANONICAL_H)
    with pytest.raises(ValueError, match="hit_times"):
        cut_episodes(tracks, [0.4, np.nan], CANONICAL_H)
    with pytest.raises(ValueError, match="canonical_H"):
        cut_episodes(tracks, hit_times(), np.eye(4))
    bad = tracks.copy()
    bad["H"] = [[1.0] * 9] * len(bad)
    with pytest.raises(ValueError, match="singular"):
        cut_episodes(bad, hit_times(), CANONICAL_H)


def test_stack_homographies_reads_lists_arrays_and_missing():
    H = CAM.H / CAM.H[2, 2]
    out = stack_homographies([H, H.reshape(-1).tolist(), None, np.nan, np.full(9, np.nan)])
    np.testing.assert_array_equal(out[0], H)
    np.testing.assert_array_equal(out[1], H)
    assert np.isnan(out[2:]).all()
    with pytest.raises(ValueError, match="row 0"):
        stack_homographies([[1.0] * 8])


# --- properties ------------------------------------------------------------------------------


@settings(max_examples=25, deadline=None)
@given(
    sides=st.lists(st.sampled_from(["far", "near"]), min_size=1, max_size=6),
    gaps=st.lists(st.integers(5, 30), min_size=6, max_size=6),
    cut=st.lists(st.tuples(st.integers(0, 199), st.integers(1, 15)), max_size=3),
)
def test_episodes_are_disjoint_matchplay_only_and_open_at_far_hits(sides, gaps, cut):
    """Whatever the hit sequence and cutaways, episodes start at a far hit's frame, never
    overlap, never hold a non-matchplay frame and end at a near hit unless flagged."""
    frames_at = np.cumsum([10] + gaps[: len(sides) - 1])
    y = {"far": 11.0, "near": -11.0}
    hits = [(f / FPS, (0.0, y[s], 1.0)) for f, s in zip(frames_at, sides, strict=True)]
    tracks, _, _ = synthetic_tracks(hits, n_frames=200)
    for start, length in cut:
        tracks.loc[start : start + length, "matchplay"] = False
    episodes, frames = cut_episodes(tracks, hit_times(hits), CANONICAL_H)
    matchplay = tracks.set_index("frame")["matchplay"]
    far_frames = {int(f) for f, s in zip(frames_at, sides, strict=True) if s == "far"}
    near_frames = {int(f) for f, s in zip(frames_at, sides, strict=True) if s == "near"}
    assert set(episodes["start_frame"]) <= far_frames
    opened = {f for f in far_frames if matchplay[f]}
    assert set(episodes["start_frame"]) == opened
    assert matchplay[frames["frame"]].all()
    assert not frames["frame"].duplicated().any()
    for e in episodes.itertuples():
        returned = "no_return" not in e.flags.split(",")
        assert returned == (e.end_frame in near_frames)
        assert returned == (not np.isnan(e.near_hit_t))
