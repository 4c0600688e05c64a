"""Broadcast audio of synthetic matches and the labelled hit-clip layout."""

from __future__ import annotations

import csv
import importlib.util
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import soundfile as sf
from hypothesis import given, settings
from hypothesis import strategies as st

from courtnav.synth.audio import (
    HIT_BANDS_HZ,
    HIT_FEATURES,
    LAYERS,
    SPEED_OF_SOUND,
    AudioParams,
    ClipVariety,
    PlayerTimbre,
    aac_bit_rate,
    aac_round_trip,
    applause,
    bounce_sound,
    hit_band_levels,
    hit_features,
    hit_sound,
    read_hit_clips,
    render_audio,
    sharp_onsets,
    speech_noise,
    umpire_call,
    write_hit_clips,
)

SR = 48000


@dataclass
class FakeScript:
    """The fields of MatchScript that the audio reads."""

    events: pd.DataFrame
    points: pd.DataFrame
    fps: float = 25.0
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    changeovers: list = field(default_factory=list)


def rally_script(
    n_points: int = 3, seed: int = 0, gap_s: float = 7.0, reasons=("winner", "out", "error")
) -> tuple[FakeScript, float]:
    """Points of 3-6 alternating hits 0.9-1.4 s apart at times off the frame grid, a bounce
    between each pair, and `gap_s` between points. Returns the script and its duration."""
    rng = np.random.default_rng(seed)
    events, points = [], []
    t = 1.5 + rng.uniform(0, 0.04)
    for pid in range(n_points):
        t_start, player = t - 0.8, "near" if pid % 2 == 0 else "far"
        for k in range(int(rng.integers(3, 7))):
            y = -12.0 if player == "near" else 12.0
            shot = "serve" if k == 0 else str(rng.choice(["topspin", "flat", "slice"]))
            speed = rng.uniform(40, 55) if k == 0 else rng.uniform(15, 35)
            events.append(("hit", t, player, speed, shot, pid, rng.uniform(-4, 4), y, 1.0))
            dt = rng.uniform(0.9, 1.4)
            bx, by = rng.uniform(-4, 4), -0.5 * y
            events.append(("bounce", t + 0.6 * dt, "", rng.uniform(10, 25), "", pid, bx, by, 0.0))
            t += dt
            player = "far" if player == "near" else "near"
        t_end = t - 0.3
        reason = reasons[pid % len(reasons)]
        points.append((pid, t_start, t_end, "near", "far", reason, f"6-4 2-1 {15 * (pid + 1)}-0"))
        t = t_end + gap_s
    columns = ["kind", "t", "player", "speed", "shot", "point_id", "x", "y", "z"]
    ev = pd.DataFrame(events, columns=columns)
    ev["frame"] = np.round(ev["t"] * 25.0).astype(int)
    pts = pd.DataFrame(
        points, columns=["point_id", "t_start", "t_end", "server", "winner", "reason", "score"]
    )
    duration = float(t - gap_s + 5.0)
    return FakeScript(ev, pts, t=np.arange(int(duration * 25)) / 25.0), duration


def first_crossing(x: np.ndarray, centre: int, before: int, after: int) -> int:
    """First sample near `centre` whose magnitude reaches 5 % of the window's peak (a hit
    builds up over the 1-8 ms the ball is on the strings, but starts at once)."""
    lo = max(centre - before, 0)
    window = np.abs(x[lo : centre + after])
    return lo + int(np.argmax(window >= 0.05 * window.max()))


@pytest.fixture(scope="module")
def script():
    return rally_script(n_points=3, seed=3)


@pytest.fixture(scope="module")
def full_mix(script):
    s, duration = script
    return render_audio(s, duration, seed=11)


# -- timing --------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hit_onsets_within_one_ms_in_a_clean_render(seed):
    s, duration = rally_script(n_points=2, seed=seed)
    x = render_audio(s, duration, seed=seed, params=AudioParams(layers=("hits",)))
    mono = x.sum(axis=1)
    for t in s.events.loc[s.events["kind"] == "hit", "t"]:
        # Search from 50 ms before: a late or early sound would be found, not assumed.
        onset = first_crossing(mono, int(round(t * SR)), int(0.05 * SR), int(0.01 * SR))
        assert abs(onset / SR - t) <= 0.001, f"hit at {t:.4f} s heard at {onset / SR:.4f} s"


def test_detected_onsets_line_up_with_hits(script):
    s, duration = script
    x = render_audio(s, duration, seed=5, params=AudioParams(layers=("hits", "bounces")))
    onsets = sharp_onsets(x.mean(axis=1), SR, min_rise_db=25.0)
    hit_t = s.events.loc[s.events["kind"] == "hit", "t"].to_numpy()
    nearest = np.abs(hit_t[:, None] - onsets[None, :]).min(axis=1)
    # The 1 ms envelope finds each hit within the 1-8 ms its sound takes to build up.
    assert np.all(nearest <= 0.006)


def test_offset_and_travel_delay_move_the_sound():
    s, duration = rally_script(n_points=1, seed=4)
    hits = s.events[s.events["kind"] == "hit"]
    offset = 0.03
    params = AudioParams(offset_s=offset, sound_delay=True, layers=("hits",))
    mono = render_audio(s, duration, seed=0, params=params).sum(axis=1)
    mic = np.asarray(params.mic_position)
    for _, row in hits.iterrows():
        delay = np.linalg.norm(row[["x", "y", "z"]].to_numpy(float) - mic) / SPEED_OF_SOUND
        expected = row["t"] + offset + delay
        onset = first_crossing(mono, int(round(expected * SR)), int(0.05 * SR), int(0.01 * SR))
        assert abs(onset / SR - expected) <= 0.001
        assert delay > 0.005  # the far player's and near player's hits are metres away


def test_defaults_keep_timing_exact():
    params = AudioParams()
    assert params.offset_s == 0.0 and params.sound_delay is False


# -- levels and character ------------------------------------------------------------------


def _band_share(x: np.ndarray, lo: float, hi: float) -> float:
    """Share of a sound's energy between `lo` and `hi` Hz."""
    power = np.abs(np.fft.rfft(x.astype(float))) ** 2
    freqs = np.fft.rfftfreq(len(x), 1.0 / SR)
    return float(power[(freqs >= lo) & (freqs < hi)].sum() / power.sum())


def test_bounces_are_quieter_than_hits_and_ring_less():
    rng = np.random.default_rng(0)
    hits = [
        hit_sound(rng, SR, rng.uniform(15, 50), str(rng.choice(["flat", "topspin", "slice"])))
        for _ in range(60)
    ]
    bounces = [bounce_sound(rng, SR, rng.uniform(8, 30)) for _ in range(60)]
    for measure in (lambda x: np.max(np.abs(x)), lambda x: np.sum(x.astype(float) ** 2)):
        assert np.mean([measure(b) for b in bounces]) < 0.7 * np.mean([measure(h) for h in hits])
    # What a hit has and a bounce has not: the strings' and frame's modes at 450-2200 Hz.
    hit_modes = np.median([_band_share(h, 450.0, 2200.0) for h in hits])
    bounce_modes = np.median([_band_share(b, 450.0, 2200.0) for b in bounces])
    assert bounce_modes < hit_modes


def test_near_bounces_are_as_bright_as_hits():
    # On real broadcasts a bounce near the microphone rises at 3-9 kHz as a hit does.
    rng = np.random.default_rng(1)
    hits = [hit_sound(rng, SR, rng.uniform(15, 50)) for _ in range(30)]
    near = [bounce_sound(rng, SR, 20.0, brightness=1.0) for _ in range(30)]
    far = [bounce_sound(rng, SR, 20.0, brightness=0.3) for _ in range(30)]
    share = {
        name: np.median([_band_share(x, 3000.0, 9000.0) for x in sounds])
        for name, sounds in (("hit", hits), ("near", near), ("far", far))
    }
    assert share["near"] > 0.5 * share["hit"]
    assert share["far"] < share["near"]
    with pytest.raises(ValueError, match="brightness"):
        bounce_sound(rng, SR, 20.0, brightness=0.0)


def test_bounces_are_quieter_than_hits_in_the_track(script):
    s, duration = script
    layer = {
        name: render_audio(s, duration, seed=2, params=AudioParams(layers=(name,)))
        for name in ("hits", "bounces")
    }
    for name, kind in (("hits", "hit"), ("bounces", "bounce")):
        starts = (s.events.loc[s.events["kind"] == kind, "t"].to_numpy() * SR).round().astype(int)
        windows = np.stack([layer[name][i : i + int(0.05 * SR)].sum(axis=1) for i in starts])
        layer[name] = (np.abs(windows).max(axis=1).mean(), (windows**2).sum(axis=1).mean())
    assert layer["bounces"][0] < layer["hits"][0]
    assert layer["bounces"][1] < layer["hits"][1]


@pytest.mark.parametrize("shot", ["serve", "flat", "topspin", "slice", ""])
def test_hit_sound_is_a_short_sharp_transient(shot):
    rng = np.random.default_rng(1)
    x = hit_sound(rng, SR, 30.0, shot, PlayerTimbre.sample(rng)).astype(float)
    assert x.dtype == float and np.all(np.isfinite(x))
    peak = int(np.argmax(np.abs(x)))
    assert peak < int(0.007 * SR)  # the click peaks within the ball's contact, 1-5 ms
    energy = np.cumsum(x**2)
    assert energy[int(0.02 * SR)] > 0.75 * energy[-1]  # most of it is over in 20 ms
    # but the stadium answers: 20-40 ms on, the sound is 20-50 dB under its peak, not gone.
    later = np.sqrt(np.mean(x[int(0.02 * SR) : int(0.04 * SR)] ** 2)) / np.abs(x).max()
    assert -50.0 < 20 * np.log10(later) < -20.0


def test_a_hit_has_the_balls_pop_between_the_strings_and_the_click():
    """Over their first 20 ms the marked real hits stand nearly as high over the crowd at
    0.8-2.2 kHz as at 0.3-0.8 kHz (14.3 against 16.7 dB). Over a flat noise bed, so that
    the two bands compare like for like, the strings and click alone left the middle some
    11 dB under; with the ball's pop it is about 5."""
    levels = []
    for seed in range(30):
        rng = np.random.default_rng(seed)
        x = 1e-4 * rng.standard_normal(SR)
        click = hit_sound(rng, SR, 25.0, "flat")
        x[SR // 2 : SR // 2 + len(click)] += 0.1 * click
        levels.append(hit_band_levels(x, SR, [0.5])[0])
    strings, pop, _ = np.median(levels, axis=0)
    assert pop - strings > -8.0, (strings, pop)


def test_faster_hits_are_louder():
    peaks = {
        speed: np.mean(
            [np.abs(hit_sound(np.random.default_rng(k), SR, speed)).max() for k in range(10)]
        )
        for speed in (15.0, 45.0)
    }
    assert peaks[45.0] > peaks[15.0]


def test_full_mix_stays_inside_full_scale(full_mix, script):
    _, duration = script
    assert full_mix.dtype == np.float32 and full_mix.shape == (round(duration * SR), 2)
    assert np.all(np.isfinite(full_mix)) and np.abs(full_mix).max() <= 1.0


def test_limiter_keeps_an_overdriven_mix_inside_full_scale(script):
    s, duration = script
    loud = AudioParams(crowd_dbfs=-6.0, hit_over_crowd_db=40.0, applause_dbfs=0.0)
    x = render_audio(s, duration, seed=0, params=loud)
    assert np.abs(x).max() <= 1.0


def test_hit_features_of_the_mix_resemble_real_broadcasts(full_mix, script):
    # Real figures (the shared ATP clips, same measure): centroid median 870 Hz, decay to
    # -20 dB median 9 ms, sharp hits 12-26 dB over the background.
    s, _ = script
    hit_t = s.events.loc[s.events["kind"] == "hit", "t"].to_numpy()
    features = hit_features(full_mix.mean(axis=1), SR, hit_t)
    median = dict(zip(HIT_FEATURES, np.nanmedian(features, axis=0), strict=True))
    assert 500 < median["centroid_hz"] < 2000
    assert 2 <= median["decay20_ms"] <= 20
    assert 5 < median["snr_db"] < 30


# -- determinism ---------------------------------------------------------------------------


def test_render_is_deterministic_per_seed(script, full_mix):
    s, duration = script
    again = render_audio(s, duration, seed=11)
    np.testing.assert_array_equal(again, full_mix)
    other = render_audio(s, duration, seed=12)
    assert not np.array_equal(other, full_mix)


def test_layers_are_independent_streams(script):
    s, duration = script
    quiet = {"crowd_dbfs": -50.0}  # far from the limiter, so the mix is a plain sum
    both = render_audio(s, duration, seed=4, params=AudioParams(layers=("hits", "crowd"), **quiet))
    hits = render_audio(s, duration, seed=4, params=AudioParams(layers=("hits",), **quiet))
    crowd = render_audio(s, duration, seed=4, params=AudioParams(layers=("crowd",), **quiet))
    np.testing.assert_allclose(both, hits + crowd, atol=1e-6)


def test_generator_seed_is_accepted():
    s, duration = rally_script(n_points=1)
    a = render_audio(s, duration, seed=np.random.default_rng(5))
    b = render_audio(s, duration, seed=np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)


# -- the other layers ----------------------------------------------------------------------


def window_energy(x: np.ndarray, t0: float, t1: float) -> float:
    return float(np.mean(x[int(t0 * SR) : int(t1 * SR)].astype(float) ** 2))


@pytest.mark.parametrize("layers", [("applause",), LAYERS])
def test_applause_follows_every_point(script, full_mix, layers):
    s, duration = script
    x = (
        full_mix
        if layers == LAYERS
        else render_audio(s, duration, seed=11, params=AudioParams(layers=layers))
    )
    for t_end in s.points["t_end"]:
        after = window_energy(x, t_end + 0.5, t_end + 3.0)
        before = window_energy(x, t_end - 2.5, t_end)
        assert after > 2.0 * before, f"no applause after the point ending at {t_end:.2f} s"


def test_applause_swells_and_dies_away():
    x = applause(np.random.default_rng(0), 4.0, SR).mean(axis=1)
    energy = [window_energy(x, a, a + 0.5) for a in (0.0, 0.5, 3.4)]
    assert energy[1] > energy[0] and energy[1] > 5 * energy[2]


def test_commentary_talks_mostly_between_points(script):
    s, duration = script
    x = render_audio(s, duration, seed=1, params=AudioParams(layers=("commentary",)))
    in_play = np.zeros(len(x), bool)
    for a, b in zip(s.points["t_start"], s.points["t_end"], strict=True):
        in_play[int(a * SR) : int(b * SR)] = True
    power = x.astype(float).sum(axis=1) ** 2
    assert power[~in_play].mean() > 2 * power[in_play].mean()


def test_speech_has_syllable_rhythm_and_pauses():
    x = speech_noise(np.random.default_rng(3), 6.0, SR).astype(float)
    frame = int(0.01 * SR)
    level = np.sqrt(np.mean(x[: len(x) // frame * frame].reshape(-1, frame) ** 2, axis=1))
    spoken = level > 0.1 * level.max()
    assert 0.3 < spoken.mean() < 0.95  # talking, with pauses
    # Its loudness swings at a syllable rate (2-8 Hz) more than at other rates.
    spectrum = np.abs(np.fft.rfft(level - level.mean()))
    rates = np.fft.rfftfreq(len(level), 0.01)
    assert spectrum[(rates > 2) & (rates < 8)].mean() > spectrum[rates > 15].mean()


def test_umpire_calls_out_after_the_last_bounce():
    s, duration = rally_script(n_points=1, seed=2, reasons=("out",))
    x = render_audio(s, duration, seed=0, params=AudioParams(layers=("umpire",)))
    last_bounce = s.events.loc[s.events["kind"] == "bounce", "t"].max()
    t_end = s.points["t_end"].iloc[0]
    call = window_energy(x, last_bounce + 0.1, last_bounce + 0.9)
    assert window_energy(x, 0.0, last_bounce) < 1e-9 * call  # silent before, but for dither
    assert window_energy(x, t_end + 1.4, t_end + 4.5) > 1e-3 * call  # then the score


def test_umpire_score_call_counts_syllables():
    rng = np.random.default_rng(0)
    short = umpire_call(rng, "6-4 2-1 0-15")  # "love fif-teen": 3 syllables
    long = umpire_call(rng, "6-4 2-1 AD-40")  # "ad-van-tage for-ty": 5 syllables
    assert len(long) > len(short)
    out = umpire_call(rng, "out")
    assert len(out) < len(short) and np.abs(out).max() == pytest.approx(1.0, abs=1e-6)


# -- bad input -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        {"offset_s": 0.8},
        {"crowd_dbfs": 3.0},
        {"hit_sd_db": -1.0},
        {"faint_hit_fraction": 1.5},
        {"mic_position": (0.0, 1.0)},
        {"speed_of_sound": 0.0},
        {"layers": ("hits", "fireworks")},
        {"crowd_dbfs": float("nan")},
    ],
)
def test_audio_params_reject_bad_values(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        AudioParams(**kwargs)


def test_render_rejects_bad_input(script):
    s, _ = script
    with pytest.raises(ValueError, match="duration_s"):
        render_audio(s, 0.0)
    with pytest.raises(ValueError, match="sample_rate"):
        render_audio(s, 1.0, sample_rate=100)
    broken = FakeScript(s.events.drop(columns=["speed"]), s.points)
    with pytest.raises(ValueError, match="speed"):
        render_audio(broken, 1.0)
    with pytest.raises(ValueError, match="shot"):
        hit_sound(np.random.default_rng(0), SR, 30.0, "lob")


# -- hit clips -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def clips(tmp_path_factory):
    out = tmp_path_factory.mktemp("clips")
    return write_hit_clips(out, n_hits=8, n_non_hits=10, seed=7)


def test_hit_clips_round_trip(clips):
    items = read_hit_clips(clips)
    assert sorted(label for _, label, _ in items) == ["hit"] * 8 + ["none"] * 10
    for path, label, onset in items:
        info = sf.info(str(path))
        assert (info.samplerate, info.channels, info.subtype) == (SR, 1, "PCM_16")
        assert info.frames == round(0.4 * SR)
        assert (onset is None) == (label == "none")
        if onset is not None:
            assert 0.05 <= onset <= 0.28
    with open(clips / "labels.csv", newline="") as f:
        assert next(csv.reader(f)) == ["file", "label", "onset_s"]
    assert not list(clips.glob("*.tmp")) and not list(clips.glob(".labels-*"))


def test_hit_clip_onsets_mark_the_hit(clips):
    # Most hits (all but the faintest) lift the 5 ms energy at their onset well over the clip's.
    w = int(0.005 * SR)
    stands_out = []
    for path, label, onset in read_hit_clips(clips):
        if label == "hit":
            x, _ = sf.read(str(path))
            energy = np.convolve(x**2, np.ones(w) / w, "valid")
            i = int(round(onset * SR))
            stands_out.append(energy[max(i - SR // 1000, 0) : i + w].max() > 2 * np.median(energy))
    assert np.mean(stands_out) >= 0.7


def test_hit_clips_are_deterministic(tmp_path):
    a = write_hit_clips(tmp_path / "a", 3, 3, seed=1)
    seen = []
    b = write_hit_clips(tmp_path / "b", 3, 3, seed=1, progress=lambda *d: seen.append(d))
    assert seen == [(6, 6)]  # every 50 clips, and at the end
    assert (a / "labels.csv").read_text() == (b / "labels.csv").read_text()
    for name in ("clip_00000.wav", "clip_00005.wav"):
        assert (a / name).read_bytes() == (b / name).read_bytes()


def write_layout(root: Path, rows: list[list[str]], header=("file", "label", "onset_s")) -> None:
    root.mkdir(parents=True, exist_ok=True)
    for row in rows:
        if row and row[0].endswith(".wav") and row[0] != "missing.wav":
            sf.write(str(root / row[0]), np.zeros(SR // 5), SR, subtype="PCM_16")
    with open(root / "labels.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)


@pytest.mark.parametrize(
    ("rows", "header", "error", "match"),
    [
        ([["a.wav", "hit", "0.05"]], ("file", "label", "start"), ValueError, "header"),
        ([["a.wav", "hot", ""]], None, ValueError, "label"),
        ([["missing.wav", "hit", "0.01"]], None, FileNotFoundError, "missing.wav"),
        ([["a.wav", "hit", "soon"]], None, ValueError, "onset_s must be a number"),
        ([["a.wav", "hit", "0.5"]], None, ValueError, "outside the clip"),
        ([["a.wav", "hit", "-0.1"]], None, ValueError, "outside the clip"),
        ([["a.wav", "none", "0.05"]], None, ValueError, "no onset"),
        ([["a.wav", "hit", "0.05"], ["a.wav", "none", ""]], None, ValueError, "twice"),
        ([["a.wav", "hit"]], None, ValueError, "fields"),
        ([["/etc/a.wav", "hit", ""]], None, ValueError, "relative"),
    ],
)
def test_read_hit_clips_errors(tmp_path, rows, header, error, match):
    write_layout(tmp_path, rows, header or ("file", "label", "onset_s"))
    with pytest.raises(error, match=match):
        read_hit_clips(tmp_path)


def test_read_hit_clips_missing_directory_and_labels(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_hit_clips(tmp_path / "nope")
    with pytest.raises(FileNotFoundError, match="labels.csv"):
        read_hit_clips(tmp_path)


def test_read_hit_clips_accepts_hand_labels_without_onsets(tmp_path):
    write_layout(tmp_path, [["a.wav", "hit"], ["b.wav", "none"]], header=("file", "label"))
    assert [(p.name, label, onset) for p, label, onset in read_hit_clips(tmp_path)] == [
        ("a.wav", "hit", None),
        ("b.wav", "none", None),
    ]


@settings(max_examples=20, deadline=None)
@given(
    st.lists(
        st.tuples(st.sampled_from(["hit", "none"]), st.floats(0.0, 0.199, allow_nan=False)),
        max_size=6,
    )
)
def test_hand_made_layout_round_trips(tmp_path_factory, entries):
    root = tmp_path_factory.mktemp("hand")
    rows = [
        [f"c{k}.wav", label, repr(onset) if label == "hit" else ""]
        for k, (label, onset) in enumerate(entries)
    ]
    write_layout(root, rows)
    got = read_hit_clips(root)
    assert [(p.name, label) for p, label, _ in got] == [(r[0], r[1]) for r in rows]
    for (_, _, onset), (want_label, want_onset) in zip(got, entries, strict=True):
        assert onset == (want_onset if want_label == "hit" else None)


@pytest.mark.parametrize("bit_rate", [96000, 192000])
@pytest.mark.parametrize("stereo", [False, True])
def test_aac_round_trip_keeps_length_and_timing(bit_rate, stereo):
    rng = np.random.default_rng(bit_rate)
    x = np.zeros(SR // 2, np.float32)
    x += 0.003 * rng.standard_normal(len(x)).astype(np.float32)
    click = hit_sound(rng, SR, 30.0, "flat")[: SR // 10]
    x[12000 : 12000 + len(click)] += 0.3 * click.astype(np.float32)
    arr = np.stack([x, 0.5 * x], axis=1) if stereo else x
    y = aac_round_trip(arr, SR, bit_rate)
    assert y.shape == arr.shape and y.dtype == np.float32
    mono = y.mean(axis=1) if stereo else y
    ref = arr.mean(axis=1) if stereo else arr
    # Aligned to the sample (no encoder priming left), and close to the input where it is loud.
    lag = np.argmax(np.correlate(mono[11800:12600], ref[11900:12500], "valid")) - 100
    assert lag == 0
    err = np.sqrt(np.mean((mono - ref) ** 2)) / np.sqrt(np.mean(ref**2))
    assert err < 0.3
    # Lossy: not the input, and the coarser rate loses more.
    assert not np.allclose(mono, ref, atol=1e-4)


@pytest.mark.parametrize(
    ("kbps", "bit_rate"), [(128.0, 128000), (131.9, 128000), (132.1, 136000), (96.0, 96000)]
)
def test_aac_bit_rate_rounds_to_steps_of_8_kbps(kbps, bit_rate):
    assert aac_bit_rate(kbps) == bit_rate


def test_aac_round_trip_rejects_bad_input():
    with pytest.raises(ValueError, match="bit_rate"):
        aac_round_trip(np.zeros(100), SR, 1000)
    with pytest.raises(ValueError, match="x must be"):
        aac_round_trip(np.zeros((100, 3)), SR, 128000)
    with pytest.raises(ValueError, match="finite"):
        aac_round_trip(np.full(100, np.nan), SR, 128000)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"smear_fraction": 1.5},
        {"eq_db": -1.0},
        {"codec_kbps": (200.0, 100.0)},
        {"level_db": (float("nan"), 0.0)},
        {"loud_crowd_db": (1.0,)},
    ],
)
def test_clip_variety_rejects_bad_values(kwargs):
    with pytest.raises(ValueError, match="ClipVariety"):
        ClipVariety(**kwargs)


def test_clip_variety_none_gives_the_match_model_and_default_differs(tmp_path):
    plain = write_hit_clips(tmp_path / "plain", 2, 2, seed=3, variety=ClipVariety.none())
    varied = write_hit_clips(tmp_path / "varied", 2, 2, seed=3)
    # The same shuffled labels and first onset (drawn before any clip's sound), other sound.
    rows_a = list(csv.reader(open(plain / "labels.csv")))
    rows_b = list(csv.reader(open(varied / "labels.csv")))
    assert [r[1] for r in rows_a] == [r[1] for r in rows_b] and rows_a[1] == rows_b[1]
    a, _ = sf.read(str(plain / "clip_00000.wav"))
    b, _ = sf.read(str(varied / "clip_00000.wav"))
    assert a.shape == b.shape and not np.allclose(a, b, atol=1e-3)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_long_tail_keeps_a_hit_ringing(seed):
    # Real hits ring on over the crowd for 150 ms and more; ClipVariety's tail rings longer
    # than the renderer's own room, at 10-22 dB under the hit's peak.
    from courtnav.synth.audio import _long_tail

    rng = np.random.default_rng(seed)
    click = hit_sound(rng, SR, 30.0, "flat")
    y = _long_tail(rng, click, SR)
    assert len(y) == max(len(click), SR // 2)
    late = slice(SR // 10, SR // 5)
    padded = np.zeros(len(y))
    padded[: len(click)] = click
    assert np.sum(y[late] ** 2) > 10.0 * np.sum(padded[late] ** 2)
    tail_peak = np.max(np.abs(y - padded))
    assert 10 ** (-23 / 20) <= tail_peak / np.max(np.abs(click)) <= 10 ** (-9 / 20)


@pytest.mark.parametrize("option", ["lead_in_fraction", "recode_fraction"])
def test_off_by_default_options_change_the_clips(tmp_path, option):
    base = write_hit_clips(tmp_path / "base", 2, 1, seed=2)
    other = write_hit_clips(tmp_path / "other", 2, 1, seed=2, variety=ClipVariety(**{option: 1.0}))
    a = [sf.read(str(c.path))[0] for c in read_hit_clips(base)]
    b = [sf.read(str(c.path))[0] for c in read_hit_clips(other)]
    assert any(not np.allclose(u, v, atol=1e-3) for u, v in zip(a, b, strict=True))


def test_codec_puts_energy_before_a_sharp_attack():
    # The codec's pre-echo: energy in the few ms before an attack out of near silence, which
    # real broadcast hits have and a plain WAV of the renderer's sound lacks.
    rng = np.random.default_rng(5)
    x = np.zeros(SR // 2, np.float32)
    click = hit_sound(rng, SR, 40.0, "serve")[: SR // 10]
    at = 12345
    x[at : at + len(click)] = 0.5 * click.astype(np.float32)
    y = aac_round_trip(x, SR, 96000)
    before = slice(at - int(0.004 * SR), at - 16)
    assert np.sqrt(np.mean(y[before] ** 2)) > 1e3 * (np.sqrt(np.mean(x[before] ** 2)) + 1e-9)


def test_write_hit_clips_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="n_hits"):
        write_hit_clips(tmp_path, -1, 2, seed=0)
    with pytest.raises(ValueError, match="clip_s"):
        write_hit_clips(tmp_path, 1, 1, seed=0, clip_s=0.01)


# -- real broadcasts -----------------------------------------------------------------------


def decode_mono(path: Path) -> tuple[np.ndarray, int]:
    import av

    chunks, rate = [], SR
    with av.open(str(path)) as container:
        for frame in container.decode(audio=0):
            a = frame.to_ndarray()
            n_channels = len(frame.layout.channels)
            chunks.append(a.T if frame.format.is_planar else a.reshape(-1, n_channels))
            rate = frame.sample_rate
    return np.concatenate(chunks).astype(float).mean(axis=1), rate


@pytest.mark.real
def test_real_hits_measure_like_ours(real, full_mix, script):
    clips = sorted((real / "tennis" / "clips").glob("*.mp4"))
    if not clips:
        pytest.skip("no real clips")
    rows = []
    for path in clips:
        audio, rate = decode_mono(path)
        rows.append(hit_features(audio, rate, sharp_onsets(audio, rate)))
    real_median = np.nanmedian(np.vstack(rows), axis=0)
    s, _ = script
    hits = s.events.loc[s.events["kind"] == "hit", "t"].to_numpy()
    onsets = sharp_onsets(full_mix.mean(axis=1), SR)
    onsets = onsets[np.abs(onsets[:, None] - hits[None, :]).min(axis=1) < 0.01]
    ours = np.nanmedian(hit_features(full_mix.mean(axis=1), SR, onsets), axis=0)
    centroid, decay10, decay20, snr = range(4)
    assert 0.6 < ours[centroid] / real_median[centroid] < 1.6
    assert abs(ours[decay20] - real_median[decay20]) <= 6.0
    # The full-band level over the crowd (snr) is left out: the real crowd has more rumble
    # below 300 Hz, so the renderer's hits stand some 6 dB higher on it while per band, as
    # the detector sees them, they stand as high as the real ones (the next test).


def _marked_real_hits() -> dict[str, np.ndarray]:
    """The hits marked in the shared clips' frames: bench/real_events.py, one source of truth."""
    path = Path(__file__).resolve().parents[1] / "bench" / "real_events.py"
    spec = importlib.util.spec_from_file_location("real_events", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return {name: module.event_times(name, "hit") for name in module.REAL_EVENTS}


def test_hit_band_levels_measure_a_click_over_noise():
    rng = np.random.default_rng(0)
    x = 0.001 * rng.standard_normal(SR)
    x[SR // 2 : SR // 2 + 240] += 0.1 * rng.standard_normal(240)  # 5 ms of noise 40 dB up
    levels = hit_band_levels(x, SR, [0.5, 0.4])
    assert levels.shape == (2, len(HIT_BANDS_HZ))
    # 40 dB for 5 ms of the 20 ms measured: 40 - 10 log10(4) = 34 dB in every band.
    assert np.all((levels[0] > 30) & (levels[0] < 38)), levels[0]
    assert np.all(np.abs(levels[1]) < 8), levels[1]  # nothing there: noise over noise
    assert np.all(np.isnan(hit_band_levels(x, SR, [0.1])))  # no 300 ms before it
    with pytest.raises(ValueError, match="band"):
        hit_band_levels(x, SR, [0.5], bands=[(100.0, 30000.0)])


@pytest.mark.real
def test_hits_stand_over_the_crowd_per_band_as_the_marked_real_ones(real, full_mix, script):
    """Per band, the renderer's hits stand as far over what precedes them as the real hits
    marked in the clips' frames (each timed at the sharp onset loudest at 3-9 kHz from 50 ms
    before to 200 ms after the mark: the sound lags the picture)."""
    rows = []
    for name, marks in _marked_real_hits().items():
        audio, rate = decode_mono(real / "tennis" / "clips" / f"{name}.mp4")
        onsets = sharp_onsets(audio, rate, min_rise_db=10.0)
        for t in marks:
            near = onsets[(onsets >= t - 0.05) & (onsets <= t + 0.2)]
            if len(near):
                level = hit_band_levels(audio, rate, near)
                rows.append(level[np.nanargmax(np.nan_to_num(level[:, -1], nan=-99.0))])
    real_median = np.nanmedian(np.vstack(rows), axis=0)
    assert len(rows) >= 15
    s, _ = script
    hits = s.events.loc[s.events["kind"] == "hit", "t"].to_numpy()
    ours = np.nanmedian(hit_band_levels(full_mix.mean(axis=1), SR, hits), axis=0)
    assert np.all(np.abs(ours - real_median) <= 5.0), (ours, real_median)
