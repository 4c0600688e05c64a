"""How colourful the ball is where it is labelled: real broadcast frames against a render.

For every labelled ball, the most saturated pixel of the 3x3 around its centre (HSV), and
whether it passes the classic detector's colour gate (``ball_coloured``: hue in
``DetectorConfig.ball_hue_deg``, saturated and bright enough). The colour
bonus of the detector's score needs that gate, so when the renders' balls pass it far more
often than the real ones, the trajectory stage's score thresholds, tuned on renders, expect
a colour that real footage does not give.

- real: the shared ``tennis/ball_frames`` (YOLO boxes, any split);
- synthetic: ``--match DIR`` directories of ``courtnav synth match`` (``match.mp4`` and
  ``truth.parquet``), every ``--every``-th matchplay frame with the ball visible.

Run with::

    python bench/eval_ball_colour.py --real ../shared/real --match /tmp/ball-data/clay_s13 ...
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

from courtnav.extract.ball import DetectorConfig, ball_coloured


def ball_pixel(bgr: np.ndarray, u: float, v: float) -> np.ndarray | None:
    """The most saturated bright pixel (3,) BGR of the 3x3 around pixel (u, v), or None at
    the image's edge."""
    h, w = bgr.shape[:2]
    x, y = int(round(u)), int(round(v))
    if not (1 <= x < w - 1 and 1 <= y < h - 1):
        return None
    patch = np.ascontiguousarray(bgr[y - 1 : y + 2, x - 1 : x + 2])
    hsv = cv2.cvtColor(patch, cv2.COLOR_BGR2HSV).reshape(-1, 3).astype(np.int64)
    return patch.reshape(-1, 3)[int(np.argmax(hsv[:, 1] * hsv[:, 2]))]


def real_samples(real: Path) -> np.ndarray:
    """(N, 3) BGR pixels of the labelled balls of ``tennis/ball_frames``."""
    out = []
    for label in sorted((real / "tennis" / "ball_frames").glob("*/labels/*.txt")):
        image = label.parent.parent / "images" / (label.stem + ".jpg")
        bgr = cv2.imread(str(image))
        if bgr is None:
            continue
        for line in label.read_text().splitlines():
            parts = line.split()
            if len(parts) >= 5:
                u = float(parts[1]) * bgr.shape[1] - 0.5
                v = float(parts[2]) * bgr.shape[0] - 0.5
                if (s := ball_pixel(bgr, u, v)) is not None:
                    out.append(s)
    return np.array(out, np.uint8).reshape(-1, 3)


def match_samples(match: Path, every: int) -> np.ndarray:
    """(N, 3) BGR pixels of the visible ball in every ``every``-th matchplay frame."""
    import pandas as pd

    from courtnav.extract.media import iter_frames

    truth = pd.read_parquet(match / "truth.parquet").set_index("frame")
    out = []
    for index, _, bgr in iter_frames(match / "match.mp4"):
        if index % every:
            continue
        row = truth.loc[index]
        if row["scene"] == "matchplay" and row["ball_visible"]:
            if (s := ball_pixel(bgr, row["ball_u"], row["ball_v"])) is not None:
                out.append(s)
    return np.array(out, np.uint8).reshape(-1, 3)


def summary(pixels: np.ndarray, config: DetectorConfig) -> dict:
    """Saturation and value quartiles (0..1) of ``pixels`` (N, 3) BGR, and the share that
    passes the colour gate."""
    if not len(pixels):
        return {"balls": 0}
    hsv = cv2.cvtColor(pixels.reshape(-1, 1, 3), cv2.COLOR_BGR2HSV).reshape(-1, 3) / 255.0
    q = [25, 50, 75]
    return {
        "balls": len(pixels),
        "saturation_quartiles": np.percentile(hsv[:, 1], q).round(2).tolist(),
        "value_quartiles": np.percentile(hsv[:, 2], q).round(2).tolist(),
        "colour_gate_passed": round(float(ball_coloured(pixels, config).mean()), 3),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--real", type=Path, default=None, help="the shared real folder")
    ap.add_argument("--match", type=Path, nargs="*", default=[], help="synthetic match dirs")
    ap.add_argument("--every", type=int, default=5, help="use every N-th frame of a match")
    args = ap.parse_args()
    config = DetectorConfig()
    report = {}
    if args.real is not None:
        report["real ball_frames"] = summary(real_samples(args.real), config)
    if args.match:
        pixels = np.concatenate([match_samples(m, args.every) for m in args.match])
        report["synthetic"] = summary(pixels, config) | {"matches": [m.name for m in args.match]}
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
