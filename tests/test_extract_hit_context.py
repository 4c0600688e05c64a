"""The hit detector's rally context: candidates, context features, the fitted rescoring."""

from __future__ import annotations

import numpy as np
import pytest

from courtnav.extract.hit_context import (
    ContextConfig,
    RallyContext,
    candidate_peaks,
    context_features,
    track_candidates,
)

STEP = 0.01
CFG = ContextConfig()


def bump(p: np.ndarray, times: np.ndarray, t: float, height: float) -> None:
    """A 30 ms wide peak of `height` at `t`."""
    p[:] = np.maximum(p, height * np.exp(-0.5 * ((times - t) / 0.01) ** 2))


def rally_curves(seed: int, duration: float = 60.0):
    """Frame curves of rallies where hits and bounces alternate (a hit, its bounce 0.6 s
    later, the next hit 0.4 s after that) and look the same alone: the same P(hit) and
    attack distribution. Returns (times, p, attack, hit times, bounce times)."""
    rng = np.random.default_rng(seed)
    times = np.arange(0.0, duration, STEP)
    p = np.zeros_like(times)
    attack = rng.normal(0.0, 1.0, len(times))
    hits, bounces = [], []
    t = 1.0
    while t < duration - 3.0:
        for _ in range(int(rng.integers(3, 8))):
            if t > duration - 1.0:  # the bounce must fall inside the track
                break
            hits.append(t)
            bounces.append(t + 0.6 + rng.normal(0, 0.03))
            t += 1.0 + rng.normal(0, 0.03)
        t += rng.uniform(2.5, 4.0)  # between points
    for t in hits + bounces:
        height = rng.uniform(0.2, 0.9)
        bump(p, times, t, height)
        k = int(round(t / STEP))
        attack[k] = 10.0 + 20.0 * height
    return times, p, attack, np.array(hits), np.array(bounces)


def labelled(seed: int):
    times, p, attack, hits, _ = rally_curves(seed)
    peaks = candidate_peaks(times, p, CFG)
    labels = (np.abs(times[peaks][:, None] - hits[None, :]) <= 0.04).any(axis=1).astype(int)
    return context_features(times, p, attack, peaks, CFG), labels, p[peaks]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"candidate_threshold": 0.0}, "candidate_threshold"),
        ({"threshold": 1.0}, "threshold"),
        ({"nms_s": 0.0}, "nms_s"),
        ({"regularisation": float("inf")}, "regularisation"),
        ({"sure_threshold": 0.0}, "sure_threshold"),
        ({"sure_threshold": 1.5}, "sure_threshold"),
        ({"sure_threshold": True}, "sure_threshold"),
        ({"bin_edges_s": (-1.0, 0.5)}, "at least 3"),
        ({"bin_edges_s": (-1.0, 0.5, 0.2)}, "ascending"),
        ({"bin_edges_s": (0.1, 0.5, 1.0)}, "holding 0"),
        ({"bin_edges_s": (-1.0, 0.0, 1.0)}, "holding 0"),
    ],
)
def test_config_validates(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ContextConfig(**kwargs)


def test_candidates_are_peaks_over_the_threshold_one_per_nms():
    times = np.arange(0.0, 3.0, STEP)
    p = np.zeros_like(times)
    bump(p, times, 0.5, 0.6)
    bump(p, times, 0.55, 0.4)  # within nms_s of a higher one
    bump(p, times, 1.5, 0.03)  # under the candidate threshold
    bump(p, times, 2.0, 0.2)
    peaks = candidate_peaks(times, p, CFG)
    np.testing.assert_allclose(times[peaks], [0.5, 2.0])
    with pytest.raises(ValueError, match="matching"):
        candidate_peaks(times, p[:-1], CFG)


def test_features_see_the_neighbours_in_their_bins():
    times = np.arange(0.0, 10.0, STEP)
    p = np.zeros_like(times)
    attack = np.zeros_like(times)
    for t, h in ((5.0, 0.5), (5.6, 0.9), (4.2, 0.35)):
        bump(p, times, t, h)
        attack[int(round(t / STEP))] = 20.0 * h
    peaks = candidate_peaks(times, p, CFG)
    f = context_features(times, p, attack, peaks, CFG)
    assert f.shape == (3, CFG.feature_dim)
    row = f[np.argmin(np.abs(times[peaks] - 5.0))]
    assert row[0] == pytest.approx(0.5) and row[1] == pytest.approx(10.0)
    # Bins without the candidate's own: the next one at +0.6 s is in bin (0.45, 0.7].
    edges = np.asarray(CFG.bin_edges_s)
    others = [b for b in range(len(edges) - 1) if b != CFG.own_bin]
    bins = row[2 : 2 + 2 * len(others)]
    p_bins = dict(zip(others, bins[0::2], strict=True))
    a_bins = dict(zip(others, bins[1::2], strict=True))
    after = others.index(int(np.searchsorted(edges, 0.6)) - 1)
    before = others.index(int(np.searchsorted(edges, -0.8)) - 1)
    assert p_bins[others[after]] == pytest.approx(0.9, abs=1e-3)
    assert a_bins[others[after]] == pytest.approx(18.0 - 10.0)
    assert p_bins[others[before]] == pytest.approx(0.35, abs=1e-3)
    quiet = [b for b in others if b not in (others[after], others[before])]
    assert max(p_bins[b] for b in quiet) < 0.05
    # The strong neighbours, nearest first: (gap s, P) two before, then two after; a missing
    # one is as far as the bins reach.
    neighbours = row[2 + 2 * len(others) + 1 :].reshape(4, 2)
    np.testing.assert_allclose(
        neighbours, [[0.8, 0.35], [2.4, 0.0], [0.6, 0.9], [2.4, 0.0]], atol=1e-3
    )


def test_what_lies_past_the_track_ends_is_unknown():
    times = np.arange(0.0, 1.0, STEP)
    p = np.zeros_like(times)
    bump(p, times, 0.05, 0.8)
    attack = np.ones_like(times)
    f = context_features(times, p, attack, candidate_peaks(times, p, CFG), CFG)
    assert np.isnan(f[0, 2:4]).all()  # (-2.4, -1.8] s: before the track starts
    # No strong neighbour within the 0.95 s after it, and the span reaches 2.4 s past the
    # end: the neighbours are unknown, not absent.
    assert np.isnan(f[0, -8:]).all()
    # Long enough on both sides: a missing neighbour is as far as the span, with P 0.
    times = np.arange(0.0, 10.0, STEP)
    p = np.zeros_like(times)
    bump(p, times, 5.0, 0.8)
    f = context_features(times, p, np.ones_like(times), candidate_peaks(times, p, CFG), CFG)
    assert not np.isnan(f).any()
    np.testing.assert_allclose(f[0, -8:], [2.4, 0.0] * 4)


def test_features_look_at_the_scored_frames_only():
    times = np.arange(0.0, 10.0, STEP)
    p = np.zeros_like(times)
    bump(p, times, 2.0, 0.8)
    attack = np.zeros_like(times)
    attack[:3] = 50.0  # the rise out of the zero padding, in frames the classifier skipped
    scored = np.ones_like(times, dtype=bool)
    scored[:3] = scored[-7:] = False
    peaks = candidate_peaks(times, p, CFG)
    skipped = context_features(times, p, attack, peaks, CFG, scored)
    seen = context_features(times, p, attack, peaks, CFG)
    first_bin = slice(2, 4)  # (-2.4, -1.8] s: frames 0..19, three of them unscored
    assert seen[0, 3] == pytest.approx(50.0)
    assert skipped[0, first_bin].tolist() == [0.0, 0.0]
    with pytest.raises(ValueError, match="scored"):
        context_features(times, p, attack, peaks, CFG, scored[:-1])
    with pytest.raises(ValueError, match="scored frames"):
        context_features(times, p, attack, np.array([1]), CFG, scored)
    # A track's candidates are those within the scored frames, with their features.
    bump(p, times, 9.97, 0.6)  # in the last, unscored frames
    peaks, features = track_candidates(times, p, attack, CFG, scored)
    assert times[peaks].tolist() == [2.0]
    np.testing.assert_array_equal(features, skipped)
    assert len(track_candidates(times, p, attack, CFG)[0]) == 2


def test_context_tells_hits_from_bounces_that_sound_alike():
    x_train, y_train, _ = labelled(1)
    x_test, y_test, p_test = labelled(2)
    context = RallyContext.fit(x_train, y_train, CFG)
    accuracy = np.mean((context.probabilities(x_test) >= 0.5) == y_test)
    # A candidate's own P(hit) says nothing here: hits and bounces share its distribution.
    own_best = max(np.mean((p_test >= t) == y_test) for t in np.linspace(0.1, 0.9, 17))
    # (Measured 0.94: the misses are at the ends of rallies, where a neighbour is missing.)
    assert accuracy >= 0.9
    assert own_best <= 0.7


def test_round_trip_through_arrays():
    x, y, _ = labelled(3)
    context = RallyContext.fit(x, y, CFG)
    again = RallyContext.from_arrays(CFG, context.arrays())
    np.testing.assert_array_equal(again.probabilities(x), context.probabilities(x))
    arrays = context.arrays()
    del arrays["bias"]
    with pytest.raises(ValueError, match="bias"):
        RallyContext.from_arrays(CFG, arrays)
    older = context.arrays() | {"weight": np.zeros(CFG.feature_dim - 2)}
    with pytest.raises(ValueError, match="fit it again"):
        RallyContext.from_arrays(CFG, older)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda x, y: (x, np.zeros_like(y)), "both"),
        (lambda x, y: (x[:, :-1], y), "features must be"),
        (lambda x, y: (np.where(np.arange(x.size).reshape(x.shape) == 0, np.inf, x), y), "inf"),
    ],
)
def test_fit_rejects_bad_training_data(change, match):
    x, y, _ = labelled(4)
    with pytest.raises(ValueError, match=match):
        RallyContext.fit(*change(x, y), CFG)


def test_rejects_malformed_weights():
    dim = CFG.feature_dim
    with pytest.raises(ValueError, match="std"):
        RallyContext(CFG, np.zeros(dim), np.zeros(dim), np.zeros(dim), 0.0)
    with pytest.raises(ValueError, match="weight"):
        RallyContext(CFG, np.zeros(dim), np.ones(dim), np.zeros(dim - 1), 0.0)


def test_an_unknown_feature_counts_as_the_training_mean():
    x, y, _ = labelled(5)
    x[:40, 2:4] = np.nan  # the first candidates' earliest bin lies before the track
    context = RallyContext.fit(x, y, CFG)
    assert np.all(np.isfinite(context.mean)) and np.all(np.isfinite(context.std))
    np.testing.assert_allclose(context.mean[2:4], np.nanmean(x[:, 2:4], axis=0))
    row = x[50:51].copy()
    unknown = row.copy()
    unknown[0, 2:4] = np.nan
    at_mean = row.copy()
    at_mean[0, 2:4] = context.mean[2:4]
    np.testing.assert_allclose(context.probabilities(unknown), context.probabilities(at_mean))
    # A feature unknown in every training row: mean 0, std 1, and no weight it could use.
    x[:, 4:6] = np.nan
    never = RallyContext.fit(x, y, CFG)
    assert never.mean[4:6].tolist() == [0.0, 0.0] and never.std[4:6].tolist() == [1.0, 1.0]
    assert np.all(np.isfinite(never.probabilities(x)))


@pytest.mark.parametrize("sure", [0.95, None])
def test_a_candidate_the_classifier_is_sure_of_stays_whatever_its_context(sure):
    config = ContextConfig(sure_threshold=sure)
    x, y, _ = labelled(6)
    context = RallyContext.fit(x, y, config)
    # Curves with one sure hit whose context (a strong sound 0.6 s before, as a bounce
    # has) the fitted model reads as a bounce's.
    times = np.arange(0.0, 10.0, STEP)
    p = np.zeros_like(times)
    attack = np.zeros_like(times)
    for t, h in ((4.4, 0.9), (5.0, 0.99)):
        bump(p, times, t, h)
        attack[int(round(t / STEP))] = 10.0 + 20.0 * h
    peaks, prob = context.score(times, p, attack)
    k = int(np.argmin(np.abs(times[peaks] - 5.0)))
    model = context.probabilities(context_features(times, p, attack, peaks, config))
    assert model[k] < 0.5
    if sure is None:
        np.testing.assert_array_equal(prob, model)
    else:
        assert prob[k] == pytest.approx(p[peaks[k]])
        others = np.arange(len(peaks)) != k
        np.testing.assert_array_equal(prob[others], model[others])
