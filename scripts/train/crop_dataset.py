"""Cuts a dataset rendered by `guard render dataset` into crops at the
native pixel scale, for training: YOLO's smallest stride is 8 px, and a deer
15 m below a 640 x 640, 90-degree camera is only 10-35 px long, so the
model is trained on CROP x CROP pieces (deer kept at full size) and then
exported at the full frame size (it is fully convolutional).

    python scripts/train/crop_dataset.py SRC DST --crop 320 --seed 0

Per image: one crop centred near a labelled deer (when there is one) and
one anywhere. A box keeps its label when at least half of it is inside
the crop. Writes DST/images/{train,val}, DST/labels/{train,val} and
DST/data.yaml. Needs Pillow.
"""
import argparse
import random
from pathlib import Path

from PIL import Image


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("src")
    ap.add_argument("dst")
    ap.add_argument("--crop", type=int, default=320)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    rng = random.Random(a.seed)
    src, dst = Path(a.src), Path(a.dst)
    n_img = n_box = 0
    for split in ["train", "val"]:
        (dst / "images" / split).mkdir(parents=True, exist_ok=True)
        (dst / "labels" / split).mkdir(parents=True, exist_ok=True)
        for img_path in sorted((src / "images" / split).glob("*.png")):
            img = Image.open(img_path).convert("RGB")
            w, h = img.size
            c = min(a.crop, w, h)
            lbl = src / "labels" / split / (img_path.stem + ".txt")
            boxes = []
            for line in lbl.read_text().splitlines() if lbl.exists() else []:
                k, cx, cy, bw, bh = (float(v) for v in line.split())
                boxes.append((int(k), (cx - bw / 2) * w, (cy - bh / 2) * h, (cx + bw / 2) * w, (cy + bh / 2) * h))
            origins = []
            if boxes:
                b = rng.choice(boxes)
                mx, my = (b[1] + b[3]) / 2, (b[2] + b[4]) / 2
                origins.append((mx - rng.uniform(0.2, 0.8) * c, my - rng.uniform(0.2, 0.8) * c))
            origins.append((rng.uniform(0, w - c), rng.uniform(0, h - c)))
            for j, (x0, y0) in enumerate(origins):
                x0 = int(min(max(x0, 0), w - c))
                y0 = int(min(max(y0, 0), h - c))
                lines = []
                for k, x1, y1, x2, y2 in boxes:
                    cx1, cy1 = max(x1, x0), max(y1, y0)
                    cx2, cy2 = min(x2, x0 + c), min(y2, y0 + c)
                    if cx2 <= cx1 or cy2 <= cy1:
                        continue
                    if (cx2 - cx1) * (cy2 - cy1) < 0.5 * (x2 - x1) * (y2 - y1):
                        continue
                    lines.append(
                        f"{k} {((cx1 + cx2) / 2 - x0) / c:.6f} {((cy1 + cy2) / 2 - y0) / c:.6f} "
                        f"{(cx2 - cx1) / c:.6f} {(cy2 - cy1) / c:.6f}"
                    )
                name = f"{img_path.stem}_c{j}"
                img.crop((x0, y0, x0 + c, y0 + c)).save(dst / "images" / split / f"{name}.png", compress_level=1)
                (dst / "labels" / split / f"{name}.txt").write_text("".join(l + "\n" for l in lines))
                n_img += 1
                n_box += len(lines)
    (dst / "data.yaml").write_text(
        f"# crops of {src} ({a.crop} px, seed {a.seed}) by scripts/train/crop_dataset.py\n"
        f"path: {dst.resolve()}\ntrain: images/train\nval: images/val\nnames:\n  0: deer\n"
    )
    print(f"{n_img} crops, {n_box} deer, into {dst}")


if __name__ == "__main__":
    main()
