"""Contact sheets of what the detector sees: real validation frames (from
scripts/eval/real_dataset.py) with `guard detect`'s boxes, and renders of the
training set's kind with their labels.

    .venv/bin/python scripts/eval/contact_sheet.py --model fixtures/models/deer-yolov8n.onnx

Writes OUT/real.png (green, thick: the model's boxes at the card's
threshold, as `guard detect --draw` draws them; magenta, thin: the labelled
deer) and docs/renders.png (green: labelled deer, orange:
ignored). The real sheet stays under out/: those photos have no licence and
never go into git. Frames are taken at fixed steps through the sorted file
names (day with deer, night with deer, empty), never picked by how the
model does on them.
"""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

TILE = 320


def fail(msg):
    print(f"contact_sheet: {msg}", file=sys.stderr)
    sys.exit(2)


def grid(tiles, cols=4):
    rows = []
    blank = np.zeros((TILE, TILE, 3), np.uint8)
    for i in range(0, len(tiles), cols):
        row = tiles[i : i + cols]
        row += [blank] * (cols - len(row))
        rows.append(np.hstack(row))
    return np.vstack(rows)


def fit(img):
    h, w = img.shape[:2]
    s = TILE / max(h, w)
    small = cv2.resize(img, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA)
    out = np.zeros((TILE, TILE, 3), np.uint8)
    y, x = (TILE - small.shape[0]) // 2, (TILE - small.shape[1]) // 2
    out[y : y + small.shape[0], x : x + small.shape[1]] = small
    return out


def every(names, k):
    step = max(1, len(names) // k)
    return names[::step][:k]


def main():
    here = Path(__file__).resolve().parents[2]
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", type=Path, required=True)
    ap.add_argument("--real", type=Path, default=here / "out/datasets/real-cameratrap")
    ap.add_argument("--renders", type=Path, default=here / "out/datasets/train-paper-ground-s13")
    ap.add_argument("--out", type=Path, default=here / "out/contact")
    ap.add_argument("--docs", type=Path, default=here / "docs/renders.png")
    ap.add_argument("--guard", type=Path, default=here / "target/release/guard")
    a = ap.parse_args()
    for p, what in ((a.real / "annotations.json", "scripts/eval/real_dataset.py"), (a.guard, "cargo build --release")):
        if not p.exists():
            fail(f"{p} is missing: run {what} first")
    coco = json.loads((a.real / "annotations.json").read_text())
    boxes = {}
    for an in coco["annotations"]:
        boxes.setdefault(an["image_id"], []).append(an["bbox"])
    imgs = sorted(coco["images"], key=lambda i: i["file_name"])
    day = [i for i in imgs if i["light"] == "day" and i["id"] in boxes]
    night = [i for i in imgs if i["light"] == "night" and i["id"] in boxes]
    empty = [i for i in imgs if i["id"] not in boxes]
    chosen = every(day, 8) + every(night, 4) + every(empty, 4)
    with tempfile.TemporaryDirectory() as tmp:
        files = [str(a.real / i["file_name"]) for i in chosen]
        r = subprocess.run([str(a.guard), "detect", "--model", str(a.model), "--draw", tmp, *files],
                           capture_output=True, text=True)
        if r.returncode != 0:
            fail(f"guard detect failed: {r.stderr.strip()}")
        tiles = []
        for i in chosen:
            drawn = Path(tmp) / (Path(i["file_name"]).stem + ".png")
            img = cv2.imread(str(drawn)) if drawn.exists() else None
            if img is None:
                fail(f"guard detect wrote no {drawn.name}")
            for x, y, w, h in boxes.get(i["id"], []):
                cv2.rectangle(img, (int(x), int(y)), (int(x + w), int(y + h)), (255, 0, 255), 1)
            tiles.append(fit(img))
    a.out.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(a.out / "real.png"), grid(tiles))
    print(f"wrote {a.out / 'real.png'} (8 day, 4 night, 4 empty frames; keep out of git)")

    ann = a.renders / "annotations.json"
    if not ann.exists():
        fail(f"{ann} is missing: run scripts/train/render_training_set.sh first")
    rc = json.loads(ann.read_text())
    rboxes = {}
    for an in rc["annotations"]:
        rboxes.setdefault(an["image_id"], []).append((an["bbox"], an["ignore"]))
    val = sorted((i for i in rc["images"] if "/val/" in i["file_name"]), key=lambda i: i["file_name"])
    tiles = []
    for i in every(val, 16):
        img = cv2.imread(str(a.renders / i["file_name"]))
        for (x, y, w, h), ignore in rboxes.get(i["id"], []):
            cv2.rectangle(img, (x, y), (x + w, y + h), (0, 140, 255) if ignore else (0, 220, 0), 2)
        tiles.append(fit(img))
    a.docs.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(a.docs), grid(tiles))
    print(f"wrote {a.docs}")


if __name__ == "__main__":
    main()
