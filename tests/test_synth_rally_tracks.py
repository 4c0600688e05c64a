"""Whole match tracks with hit times: writing, reading and the labels' errors."""

from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf

from courtnav.extract.hits import attack_strength
from courtnav.synth.rally_tracks import TRACK_RATE, read_rally_tracks, write_rally_tracks


@pytest.fixture(scope="module")
def two_tracks(tmp_path_factory):
    root = tmp_path_factory.mktemp("tracks")
    seen = []
    write_rally_tracks(root / "a", 2, 30.0, seed=5, progress=lambda d, t: seen.append((d, t)))
    return root / "a", seen


def test_tracks_are_written_with_their_hits(two_tracks):
    root, seen = two_tracks
    assert seen == [(1, 2), (2, 2)]
    tracks = read_rally_tracks(root)
    assert [t.path.name for t in tracks] == ["track_000.flac", "track_001.flac"]
    assert sum(len(t.hits) for t in tracks) > 0
    for track in tracks:
        info = sf.info(str(track.path))
        assert info.samplerate == TRACK_RATE and info.channels == 1
        assert info.duration == pytest.approx(30.0, abs=0.01)
        assert np.all(np.diff(track.hits) > 0) and np.all((track.hits >= 0) & (track.hits < 30))
        # Each labelled hit is a sharp rise in the sound, within a few ms of its label.
        x, _ = sf.read(str(track.path), dtype="float32")
        rise = attack_strength(x, TRACK_RATE)
        for t in track.hits:
            i = int(round(t * TRACK_RATE))
            near = rise[i - int(0.005 * TRACK_RATE) : i + int(0.01 * TRACK_RATE)].max()
            assert near > np.percentile(rise, 90), t
    assert not list(root.glob(".*"))  # no temporary files left


def test_same_seed_same_tracks(two_tracks, tmp_path):
    root, _ = two_tracks
    write_rally_tracks(tmp_path / "b", 1, 30.0, seed=5)
    assert (tmp_path / "b" / "track_000.flac").read_bytes() == (
        root / "track_000.flac"
    ).read_bytes()


@pytest.mark.parametrize(
    ("labels", "error", "match"),
    [
        ("file,when\n", ValueError, "header"),
        ("file,t\nabsent.flac,1.0\n", FileNotFoundError, "does not exist"),
        ("file,t\ntrack_000.flac,soon\n", ValueError, "line 2: t must be a number"),
        ("file,t\ntrack_000.flac,31.5\n", ValueError, "outside the track"),
        ("file,t\ntrack_000.flac,-1\n", ValueError, "outside the track"),
        ("file,t\n../track_000.flac,1\n", ValueError, "relative"),
        ("file,t\ntrack_000.flac,1,2\n", ValueError, "2 fields"),
    ],
)
def test_bad_labels_name_the_line(two_tracks, tmp_path, labels, error, match):
    root, _ = two_tracks
    (tmp_path / "track_000.flac").write_bytes((root / "track_000.flac").read_bytes())
    (tmp_path / "labels.csv").write_text(labels)
    with pytest.raises(error, match=match):
        read_rally_tracks(tmp_path)


def test_missing_labels(tmp_path):
    with pytest.raises(FileNotFoundError, match="labels.csv is missing"):
        read_rally_tracks(tmp_path)


@pytest.mark.parametrize(
    ("kwargs", "match"), [({"n_tracks": -1}, "n_tracks"), ({"duration_s": 1.0}, "duration_s")]
)
def test_write_rejects_bad_arguments(tmp_path, kwargs, match):
    args = {"n_tracks": 1, "duration_s": 30.0} | kwargs
    with pytest.raises(ValueError, match=match):
        write_rally_tracks(tmp_path, seed=0, **args)
