"""Hand check of the ball tracker on the real ATP clips, which have no ball labels.

Two steps. ``sheets`` runs ``courtnav extract``'s frame stages (court, ball, near player;
``--ball-only``: the ball tracker alone) over each clip of ``REAL/tennis/clips`` and
writes contact sheets of every ``--step``-th frame (twice the step at 60 fps): a 48 px crop
around the reported ball, shown 4x, with ticks 5 to 9 px from the centre (red where the
tracker reports the ball; magenta where it does not, the crop then centred where the track
runs between reports). A person marks each tile in a labels file, one ``TILE CODE`` or
``FIRST-LAST CODE`` per line (``#`` starts a comment):

- reported tiles: ``y`` the ball within 5 px of the centre; ``o`` the ball in the crop but
  further off; ``n`` not in the crop, the ball in play elsewhere; ``f`` no ball to be seen
  in the frame;
- unreported tiles: ``m`` the ball to be seen (a miss); ``h`` none to be seen (out of the
  picture, hidden, or still in the server's hand).

Look at the whole frame (``--wide TILE...``) where a tile cannot tell. ``score`` prints
precision y / (y + o + n + f) and recall y / (y + o + n + m) per clip and over all::

    python bench/check_ball_real.py sheets --real ../shared/real --out /tmp/rb
    python bench/check_ball_real.py wide --out /tmp/rb 31 34
    python bench/check_ball_real.py score --out /tmp/rb /tmp/rb/labels.txt

The tiles' reports are kept in OUT/tiles.json, so a later tracker's output can be compared
with them and only the tiles whose report changed checked again.
"""

from __future__ import annotations

import argparse
import json
import os
from collections import Counter, defaultdict
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2
import numpy as np
import pandas as pd

from courtnav.extract.ball import BallTracker
from courtnav.extract.media import iter_frames, probe

CROP = 24  # half the crop, px
ZOOM = 4
COLUMNS, ROWS = 7, 4
REPORTED, UNREPORTED = (0, 0, 255), (255, 0, 255)


def tiles_of(name: str, tracks: pd.DataFrame, step: int) -> list[dict]:
    """The sampled frames of one clip with the reported ball (or the track's line between
    reports where there is none)."""
    uv = tracks[["ball_u", "ball_v"]].to_numpy(float)
    ok = tracks["ball_visible"].to_numpy(bool) & np.isfinite(uv).all(axis=1)
    idx = np.arange(len(tracks))
    if not ok.any():
        return []
    guess = np.column_stack([np.interp(idx, idx[ok], uv[ok, i]) for i in (0, 1)])
    return [
        {
            "clip": name,
            "frame": int(k),
            "u": float((uv if ok[k] else guess)[k, 0]),
            "v": float((uv if ok[k] else guess)[k, 1]),
            "reported": bool(ok[k]),
        }
        for k in range(0, len(tracks), step)
    ]


def tile_image(bgr: np.ndarray, tile: dict, label: str) -> np.ndarray:
    c = CROP
    x0, y0 = int(round(tile["u"])) - c, int(round(tile["v"])) - c
    pad = cv2.copyMakeBorder(bgr, c, c, c, c, cv2.BORDER_CONSTANT, value=(0, 0, 0))
    crop = pad[y0 + c : y0 + 3 * c, x0 + c : x0 + 3 * c]
    img = cv2.resize(crop, (2 * c * ZOOM, 2 * c * ZOOM), interpolation=cv2.INTER_NEAREST)
    mid = c * ZOOM + ZOOM // 2
    colour = REPORTED if tile["reported"] else UNREPORTED
    for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        cv2.line(
            img,
            (mid + dx * 5 * ZOOM, mid + dy * 5 * ZOOM),
            (mid + dx * 9 * ZOOM, mid + dy * 9 * ZOOM),
            colour,
            1,
        )
    cv2.putText(img, label, (3, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 255, 255), 1)
    return img


def write_grid(path: Path, images: list[np.ndarray], columns: int) -> None:
    blank = np.zeros_like(images[0])
    images = images + [blank] * (-len(images) % columns)
    rows = [np.hstack(images[r : r + columns]) for r in range(0, len(images), columns)]
    cv2.imwrite(str(path), np.vstack(rows))


def pipeline_tracks(path: Path) -> pd.DataFrame:
    """The tracks of ``courtnav extract``'s frame stages (court, ball, near player) over the
    clip, every frame taken as matchplay (the matchplay filter keeps all of these clips'):
    the ball stage then also knows the near player's feet."""
    from courtnav.extract.pipeline import ExtractConfig, default_frame_stages, run_frame_stages

    stages = default_frame_stages(ExtractConfig(oracle=("hits",)))
    return run_frame_stages(iter_frames(path), stages)


def sheets(real: Path, out: Path, step: int, pipeline: bool) -> None:
    out.mkdir(parents=True, exist_ok=True)
    tiles, images = [], []
    for path in sorted((real / "tennis" / "clips").glob("*.mp4")):
        tracks = pipeline_tracks(path) if pipeline else BallTracker().track(iter_frames(path))
        tracks.to_csv(out / f"{path.stem}.csv", index=False)
        fps = probe(path).fps
        clip_tiles = tiles_of(path.stem, tracks, step * (2 if fps > 45 else 1))
        wanted = {t["frame"]: t for t in clip_tiles}
        for i, _, bgr in iter_frames(path):
            if i in wanted:
                images.append(tile_image(bgr, wanted[i], str(len(tiles))))
                tiles.append(wanted[i])
        reported = sum(t["reported"] for t in clip_tiles)
        print(f"{path.stem}: {len(clip_tiles)} tiles, {reported} reported")
    (out / "tiles.json").write_text(json.dumps(tiles))
    per = COLUMNS * ROWS
    for s in range(0, len(images), per):
        write_grid(out / f"sheet_{s // per:02d}.png", images[s : s + per], COLUMNS)
    print(f"{len(tiles)} tiles on {-(-len(images) // per)} sheets in {out}")


def wide(out: Path, real: Path, tile_ids: list[int]) -> None:
    """640x360 views of the frames of ``tile_ids`` around the tile, three to a row."""
    tiles = json.loads((out / "tiles.json").read_text())
    bad = [k for k in tile_ids if not 0 <= k < len(tiles)]
    if bad:
        raise SystemExit(f"{out / 'tiles.json'}: no tiles {bad} (it has 0-{len(tiles) - 1})")
    # Each clip decoded once, for all of its tiles asked for.
    wanted: dict[str, set[int]] = defaultdict(set)
    for k in tile_ids:
        wanted[tiles[k]["clip"]].add(tiles[k]["frame"])
    frames = {}
    for clip, numbers in wanted.items():
        for i, _, bgr in iter_frames(real / "tennis" / "clips" / f"{clip}.mp4"):
            if i in numbers:
                frames[clip, i] = bgr
            if i >= max(numbers):
                break
    images = []
    for k in tile_ids:
        tile = tiles[k]
        bgr = frames[tile["clip"], tile["frame"]]
        h, w = bgr.shape[:2]
        u, v = int(tile["u"]), int(tile["v"])
        x0, y0 = min(max(u - 320, 0), w - 640), min(max(v - 180, 0), h - 360)
        view = bgr[y0 : y0 + 360, x0 : x0 + 640].copy()
        colour = REPORTED if tile["reported"] else UNREPORTED
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            a = (u - x0 + dx * 8, v - y0 + dy * 8)
            cv2.line(view, a, (u - x0 + dx * 16, v - y0 + dy * 16), colour, 1)
        label = f"{k} {tile['clip']} f{tile['frame']}"
        cv2.putText(view, label, (10, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 255, 255), 1)
        images.append(view)
    target = out / f"wide_{'_'.join(map(str, tile_ids))}.png"
    write_grid(target, images, 3)
    print(target)


def read_labels(path: Path) -> dict[int, str]:
    if not path.is_file():
        raise SystemExit(f"{path}: no such labels file")
    labels = {}
    for number, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#")[0].strip()
        if not line:
            continue
        try:
            span, code = line.split()
            first, _, last = span.partition("-")
            tiles = range(int(first), int(last or first) + 1)
        except ValueError:
            raise SystemExit(
                f"{path}:{number}: expected 'TILE CODE' or 'FIRST-LAST CODE'"
            ) from None
        if code not in "yonfmh" or len(code) != 1:
            raise SystemExit(f"{path}:{number}: unknown code {code!r} (one of y o n f m h)")
        labels.update(dict.fromkeys(tiles, code))  # a later line overrides an earlier one
    return labels


def score(out: Path, label_files: list[Path]) -> None:
    tiles = json.loads((out / "tiles.json").read_text())
    labels: dict[int, str] = {}
    for f in label_files:
        labels |= read_labels(f)
    missing = [k for k in range(len(tiles)) if k not in labels]
    wrong = [
        k for k, c in labels.items() if k >= len(tiles) or (c in "yonf") != tiles[k]["reported"]
    ]
    if missing or wrong:
        raise SystemExit(f"tiles without a label: {missing}; codes against the report: {wrong}")
    counts: dict[str, Counter] = defaultdict(Counter)
    for k, code in labels.items():
        counts[tiles[k]["clip"]][code] += 1
        counts["all"][code] += 1
    for clip, c in sorted(counts.items(), key=lambda kv: kv[0] == "all"):
        reported = c["y"] + c["o"] + c["n"] + c["f"]
        seen = c["y"] + c["o"] + c["n"] + c["m"]
        print(
            f"{clip:16s} precision {c['y']}/{reported} = {c['y'] / max(reported, 1):.3f}  "
            f"recall {c['y']}/{seen} = {c['y'] / max(seen, 1):.3f}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    s = sub.add_parser("sheets", help="track the clips and write contact sheets")
    s.add_argument("--real", type=Path, default=Path("../shared/real"))
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--step", type=int, default=3, help="every STEP-th frame (2x at 60 fps)")
    s.add_argument(
        "--ball-only",
        action="store_true",
        help="the ball tracker alone, not with the court and player stages of `courtnav "
        "extract` (without the player's feet it cannot tell his shoes from the ball)",
    )
    w = sub.add_parser("wide", help="whole-frame views of some tiles")
    w.add_argument("--real", type=Path, default=Path("../shared/real"))
    w.add_argument("--out", type=Path, required=True)
    w.add_argument("tiles", type=int, nargs="+")
    c = sub.add_parser("score", help="precision and recall from labels files")
    c.add_argument("--out", type=Path, required=True)
    c.add_argument("labels", type=Path, nargs="+", help="later files override earlier ones")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    if args.command == "sheets":
        sheets(args.real, args.out, args.step, pipeline=not args.ball_only)
    elif args.command == "wide":
        wide(args.out, args.real, args.tiles)
    else:
        score(args.out, args.labels)


if __name__ == "__main__":
    main()
