"""Builds GUARD's real validation set: camera-trap photos of white-tailed deer
(day, and greyscale infrared at night) with boxes, and empty frames, from a
snapshot of the public repository vhshen/cameratrap.

For measuring only. These images have no licence: they stay under out/, never
in git or fixtures/, and nothing may train on them. The names listed in
fixtures/reserved-real-images.txt are left out too: they are kept for
independent checks, so no choice here (checkpoint, threshold, input size)
ever sees them.

    git clone https://github.com/vhshen/cameratrap /tmp/cameratrap
    .venv/bin/python scripts/eval/real_dataset.py --repo /tmp/cameratrap

`--repo` takes a clone's folder or a bare git directory. The images come
from the commits that still held them (the repository deleted them later):
`data/deer_train` at 16967131d025, with the boxes of
`automl_training/deer_cxl/labels_deer_cxl.csv` (normalised x0, y0 in columns
3-4 and x1, y1 in columns 7-8, counting from 0, the file name at the end of
column 1), and `data/notDeer_train` at 45f01d7bf3e6 for empty frames.

Writes OUT/images/*.jpg, OUT/labels/*.txt (YOLO, class 0 deer; an empty file
for an empty frame), OUT/annotations.json (COCO, with each image's `light`,
`day` or `night`, which `guard eval` reports apart) and OUT/manifest.json
(counts, sources, the blob of every image). Needs OpenCV and numpy (the
project's .venv has them). Safe to run again: it rebuilds OUT from scratch,
and refuses an OUT that holds anything but a set it made.
"""

import argparse
import csv
import hashlib
import io
import json
import shutil
import subprocess
import sys
from pathlib import Path

DEER_COMMIT = "16967131d025"
EMPTY_COMMIT = "45f01d7bf3e6"
LABELS = "automl_training/deer_cxl/labels_deer_cxl.csv"
DEER_DIR = "data/deer_train"
EMPTY_DIR = "data/notDeer_train"
# A photo whose colour channels differ by less than this (mean absolute
# difference, 0-255) is a greyscale infrared night frame.
GREY_LIMIT = 4.0


def fail(msg: str) -> None:
    print(f"real_dataset: {msg}", file=sys.stderr)
    sys.exit(2)


class Repo:
    """Reads objects of a git repository (a clone or a bare directory)."""

    def __init__(self, path: Path):
        git_dir = path / ".git" if (path / ".git").is_dir() else path
        if not (git_dir / "objects").is_dir():
            fail(f"--repo {path}: not a git repository (no objects/ in {git_dir})")
        self.git_dir = git_dir

    def git(self, *args: str) -> bytes:
        r = subprocess.run(["git", f"--git-dir={self.git_dir}", *args], capture_output=True)
        if r.returncode != 0:
            raise RuntimeError(r.stderr.decode(errors="replace").strip())
        return r.stdout

    def has_commit(self, commit: str) -> bool:
        try:
            return self.git("cat-file", "-t", commit).strip() == b"commit"
        except RuntimeError:
            return False

    def tree(self, commit: str, folder: str) -> dict:
        """File name -> blob id of the files in `folder` at `commit`."""
        out = {}
        for line in self.git("ls-tree", commit, folder + "/").decode().splitlines():
            meta, path = line.split("\t", 1)
            _, kind, blob = meta.split()
            if kind == "blob":
                out[path.rsplit("/", 1)[-1]] = blob
        return out

    def blob(self, blob: str) -> bytes:
        return self.git("cat-file", "blob", blob)


def reserved_names(path: Path) -> set:
    if not path.is_file():
        fail(f"--reserved {path}: no such file (it lists the images kept for independent checks)")
    names = set()
    for line in path.read_text().splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            names.add(line)
    if not names:
        fail(f"--reserved {path}: lists no file names")
    return names


def read_boxes(text: str) -> dict:
    """File name -> list of normalised [x0, y0, x1, y1]."""
    boxes = {}
    for n, row in enumerate(csv.reader(io.StringIO(text)), start=1):
        if not row:
            continue
        if len(row) < 9:
            fail(f"{LABELS}:{n}: expected at least 9 columns, got {len(row)}")
        if row[2].strip().lower() != "deer":
            continue
        try:
            x0, y0, x1, y1 = (float(row[i]) for i in (3, 4, 7, 8))
        except ValueError:
            fail(f"{LABELS}:{n}: box columns 3, 4, 7, 8 are not numbers: {row}")
        if not (0 <= x0 < x1 <= 1.0001 and 0 <= y0 < y1 <= 1.0001):
            fail(f"{LABELS}:{n}: box {x0, y0, x1, y1} is not inside the image")
        name = row[1].rsplit("/", 1)[-1]
        boxes.setdefault(name, []).append([x0, y0, min(x1, 1.0), min(y1, 1.0)])
    return boxes


def light_of(img) -> str:
    import numpy as np

    f = img.astype(np.int16)
    diff = (np.abs(f[..., 0] - f[..., 1]).mean() + np.abs(f[..., 1] - f[..., 2]).mean()) / 2
    return "night" if diff < GREY_LIMIT else "day"


def main() -> None:
    here = Path(__file__).resolve().parents[2]
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repo", type=Path, required=True, help="clone or bare git directory of vhshen/cameratrap")
    ap.add_argument("--out", type=Path, default=here / "out/datasets/real-cameratrap")
    ap.add_argument("--reserved", type=Path, default=here / "fixtures/reserved-real-images.txt")
    ap.add_argument(
        "--empty",
        type=int,
        default=600,
        help="how many empty frames to take (every k-th of the unreserved ones, in name order; default 600)",
    )
    a = ap.parse_args()
    try:
        import cv2
        import numpy as np
    except ImportError:
        fail("needs OpenCV and numpy: run scripts/setup.sh and use .venv/bin/python")
    if a.empty < 0:
        fail(f"--empty {a.empty}: expected 0 or more")

    repo = Repo(a.repo)
    for c in (DEER_COMMIT, EMPTY_COMMIT):
        if not repo.has_commit(c):
            fail(f"--repo {a.repo}: commit {c} is missing (a shallow clone? clone the whole history)")
    reserved = reserved_names(a.reserved)
    try:
        labels = repo.git("show", f"HEAD:{LABELS}").decode()
    except RuntimeError:
        labels = repo.git("show", f"{DEER_COMMIT}:{LABELS}").decode()
    boxes = read_boxes(labels)
    deer = repo.tree(DEER_COMMIT, DEER_DIR)
    empty = repo.tree(EMPTY_COMMIT, EMPTY_DIR)
    if not deer or not empty:
        fail(f"--repo {a.repo}: {DEER_DIR} or {EMPTY_DIR} is empty at its commit")

    deer_names = sorted(n for n in deer if n in boxes and n not in reserved)
    empty_pool = sorted(n for n in empty if n not in reserved)
    step = max(1, len(empty_pool) // a.empty) if a.empty else 0
    empty_names = empty_pool[::step][: a.empty] if a.empty else []

    if a.out.exists():
        # Only ever over a set this script made: never delete anything else.
        if any(a.out.iterdir()) and not (a.out / "manifest.json").is_file():
            fail(f"--out {a.out}: not empty and not a set made by this script (no manifest.json); choose another")
        shutil.rmtree(a.out)
    (a.out / "images").mkdir(parents=True)
    (a.out / "labels").mkdir()
    coco = {"images": [], "annotations": [], "categories": [{"id": 1, "name": "deer"}]}
    manifest = {
        "source": "github.com/vhshen/cameratrap (no licence: measure only, never train; never commit)",
        "deer": {"commit": DEER_COMMIT, "folder": DEER_DIR, "labels": LABELS},
        "empty": {"commit": EMPTY_COMMIT, "folder": EMPTY_DIR},
        "reserved_left_out": sorted(reserved & (set(deer) | set(empty))),
        "unlabelled_deer_frames_left_out": sorted(n for n in deer if n not in boxes and n not in reserved),
        "grey_limit": GREY_LIMIT,
        "images": [],
    }
    counts = {"day": [0, 0, 0], "night": [0, 0, 0]}  # frames with deer, boxes, empty frames
    for kind, names, blobs in (("deer", deer_names, deer), ("empty", empty_names, empty)):
        for name in names:
            if name in reserved:
                fail(f"internal: reserved {name} reached the output")
            data = repo.blob(blobs[name])
            img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
            if img is None:
                print(f"real_dataset: skipping {name}: not a decodable image", file=sys.stderr)
                continue
            h, w = img.shape[:2]
            light = light_of(img)
            (a.out / "images" / name).write_bytes(data)
            lines = []
            image_id = len(coco["images"]) + 1
            coco["images"].append(
                {"id": image_id, "file_name": f"images/{name}", "width": w, "height": h, "light": light}
            )
            for x0, y0, x1, y1 in boxes.get(name, []) if kind == "deer" else []:
                lines.append(f"0 {(x0 + x1) / 2:.6f} {(y0 + y1) / 2:.6f} {x1 - x0:.6f} {y1 - y0:.6f}")
                coco["annotations"].append(
                    {
                        "id": len(coco["annotations"]) + 1,
                        "image_id": image_id,
                        "category_id": 1,
                        "bbox": [x0 * w, y0 * h, (x1 - x0) * w, (y1 - y0) * h],
                        "area": (x1 - x0) * w * (y1 - y0) * h,
                        "iscrowd": 0,
                    }
                )
            (a.out / "labels" / (Path(name).stem + ".txt")).write_text("".join(l + "\n" for l in lines))
            c = counts[light]
            if kind == "deer":
                c[0] += 1
                c[1] += len(lines)
            else:
                c[2] += 1
            manifest["images"].append(
                {"file": name, "blob": blobs[name], "sha256": hashlib.sha256(data).hexdigest(), "light": light}
            )
    manifest["counts"] = {
        k: {"frames_with_deer": v[0], "deer": v[1], "empty_frames": v[2]} for k, v in counts.items()
    }
    (a.out / "annotations.json").write_text(json.dumps(coco))
    (a.out / "manifest.json").write_text(json.dumps(manifest, indent=1))
    (a.out / "data.yaml").write_text(f"path: {a.out.resolve()}\nval: images\nnames:\n  0: deer\n")
    (a.out / "README.txt").write_text(
        "Real camera-trap photos from github.com/vhshen/cameratrap. No licence:\n"
        "for measuring GUARD's detector only. Never train on them, never commit them.\n"
    )
    for k, v in counts.items():
        print(f"{k}: {v[0]} frames with {v[1]} deer, {v[2]} empty frames")
    print(f"left out {len(manifest['reserved_left_out'])} reserved images; written to {a.out}")


if __name__ == "__main__":
    main()
