"""Recomputes each deer's `contrast_snr` with numpy from what
`guard render frame --ids --labels` writes (the frame's PNG, its id mask
in false colour, the labels' JSON) and compares it with the renderer's:
an independent check of `render/src/frame.rs`. Exits 1 on a difference
over 1e-6 or a pixel count that disagrees.

    guard render frame --farm F --x X --y Y --alt A --light dusk --haze 0.03 \
        --deer 100,105 --out /tmp/a.png --ids /tmp/a-ids.png --labels /tmp/a.json
    .venv-train/bin/python scripts/check/check_contrast.py /tmp/a.png /tmp/a-ids.png /tmp/a.json

Needs numpy and Pillow (scripts/train/setup_train.sh).
"""
import json
import sys

import numpy as np
from PIL import Image


def deer_colour(instance):
    """The id mask's colour of a deer instance (1-based), as Frame::write_ids draws it."""
    return np.array([200 + (instance * 37) % 56, (instance * 91) % 200, (instance * 53) % 200])


def median(values):
    """The lower median, as frame.rs takes it from its histograms."""
    v = np.sort(values)
    return v[(len(v) + 1) // 2 - 1]


def contrast(rgb, this, deer, box):
    h, w, _ = rgb.shape
    x0, y0, x1, y1 = box
    grow = max(max(x1 - x0, y1 - y0) // 2, 3)
    window = (slice(max(0, y0 - grow), min(h, y1 + grow)), slice(max(0, x0 - grow), min(w, x1 + grow)))
    px, this, surround = rgb[window], this[window], ~deer[window]
    pairs = surround[:, :-1] & surround[:, 1:]
    if this.sum() == 0:
        return 0.0
    if surround.sum() < 8 or pairs.sum() < 8:
        return 1000.0
    best = 0.0
    for c in range(3):
        ch = px[..., c]
        steps = np.abs(ch[:, 1:] - ch[:, :-1])[pairs]
        sigma = max(median(steps) / (0.6745 * np.sqrt(2)), 1.0)
        best = max(best, abs(ch[this].mean() - median(ch[surround])) / sigma)
    return min(best * np.sqrt(this.sum()), 1000.0)


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    png, ids_png, labels = sys.argv[1:]
    rgb = np.asarray(Image.open(png).convert("RGB")).astype(np.int64)
    ids = np.asarray(Image.open(ids_png).convert("RGB")).astype(np.int64)
    if rgb.shape != ids.shape:
        sys.exit(f"{ids_png}: {ids.shape[1]} x {ids.shape[0]}, but {png} is {rgb.shape[1]} x {rgb.shape[0]}")
    # Deer are the only class drawn with red of 200 and more but the marker's white.
    deer = (ids[..., 0] >= 200) & ~(ids == 255).all(-1)
    bad = 0
    for label in json.load(open(labels)):
        this = (ids == deer_colour(label["index"] + 1)).all(-1)
        k = contrast(rgb, this, deer, label["box_px"])
        same = abs(k - label["contrast_snr"]) <= 1e-6 and this.sum() == label["visible_px"]
        bad += not same
        print(f"deer {label['index']}: guard {label['contrast_snr']:.6f}, numpy {k:.6f}, "
              f"{label['visible_px']} and {this.sum()} px{'' if same else '  DIFFERENT'}")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
