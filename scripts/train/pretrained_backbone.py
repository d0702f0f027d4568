"""Makes a starting checkpoint for the detector whose backbone and neck have
already seen real photographs: Ultralytics' YOLOv5n trained on COCO (80
classes of everyday things, none of them deer), its 24 backbone and neck
layers copied into Ultralytics' YOLOv5nu architecture (the same layers with
the anchor-free head GUARD's detector reads), the head left new.

Everything GUARD's detector learns of deer still comes from renders only:
COCO has no deer class, and no real deer photo is used here.

The weights are a file of the public repository ultralytics/yolov5, at a
commit only a pull request's ref still reaches (GitHub release assets are
out of reach of these machines):

    git clone https://github.com/ultralytics/yolov5 /tmp/yolov5
    git -C /tmp/yolov5 fetch origin pull/8789/head
    .venv-train/bin/python scripts/train/pretrained_backbone.py --repo /tmp/yolov5

`--repo` takes a clone's folder or a bare git directory. The file's SHA-256
is checked before use. YOLOv5's own code is not needed: its pickled modules are read as plain torch modules.

Licence: YOLOv5 at that commit is GPL-3.0, and so are weights derived from
it; the model card says so.
"""

import argparse
import hashlib
import io
import subprocess
import sys
from pathlib import Path

COMMIT = "981548a1b78a10eb4fcf575997fa7392d5f74615"
WEIGHTS = "yolov5n.pt"
SHA256 = "4f180cf23ba0717ada0badd6c685026d73d48f184d00fc159c2641284b2ac0a3"
# Layers 0-23 are the backbone and neck; 24 is YOLOv5's anchor-based head.
HEAD_LAYER = 24


def fail(msg: str) -> None:
    print(f"pretrained_backbone: {msg}", file=sys.stderr)
    sys.exit(2)


def git(git_dir: Path, *args: str) -> bytes:
    r = subprocess.run(["git", f"--git-dir={git_dir}", *args], capture_output=True)
    if r.returncode != 0:
        fail(f"git {' '.join(args)}: {r.stderr.decode(errors='replace').strip()}")
    return r.stdout


class StubPickle:
    """A pickle module for torch.load that reads YOLOv5's pickled modules
    without YOLOv5's code: each of its classes (models.*, utils.*) becomes a
    plain torch Module, which is all a state_dict needs."""

    import pickle as _pickle

    class Unpickler(_pickle.Unpickler):
        stubs: dict = {}

        def find_class(self, module, name):
            if module.split(".")[0] in ("models", "utils"):
                import torch

                key = f"{module}.{name}"
                if key not in self.stubs:
                    self.stubs[key] = type(name, (torch.nn.Module,), {"__module__": module})
                return self.stubs[key]
            return super().find_class(module, name)

    load = _pickle.load
    loads = _pickle.loads
    dump = _pickle.dump
    dumps = _pickle.dumps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repo", type=Path, required=True, help="clone or bare git directory of ultralytics/yolov5")
    ap.add_argument("--out", type=Path, default=Path("out/models/yolov5nu-coco-backbone.pt"))
    a = ap.parse_args()
    git_dir = a.repo / ".git" if (a.repo / ".git").is_dir() else a.repo
    if not (git_dir / "objects").is_dir():
        fail(f"--repo {a.repo}: not a git repository")
    r = subprocess.run(["git", f"--git-dir={git_dir}", "cat-file", "-t", COMMIT], capture_output=True)
    if r.stdout.strip() != b"commit":
        fail(f"--repo {a.repo}: commit {COMMIT[:12]} is missing: run `git fetch origin pull/8789/head` in it")
    blob = git(git_dir, "show", f"{COMMIT}:{WEIGHTS}")
    got = hashlib.sha256(blob).hexdigest()
    if got != SHA256:
        fail(f"{WEIGHTS} at {COMMIT[:12]} has SHA-256 {got}, expected {SHA256}")

    import torch

    ck = torch.load(io.BytesIO(blob), map_location="cpu", weights_only=False, pickle_module=StubPickle)
    v5 = ck["model"].float().state_dict()
    names = ck["model"].names

    from ultralytics import YOLO

    yolo = YOLO("yolov5n.yaml")
    target = yolo.model.state_dict()
    copied, skipped = {}, []
    for k, v in v5.items():
        layer = int(k.split(".")[1])
        if layer >= HEAD_LAYER:
            continue
        if k in target and target[k].shape == v.shape:
            copied[k] = v
        else:
            skipped.append(k)
    body = [k for k in target if int(k.split(".")[1]) < HEAD_LAYER]
    missing = [k for k in body if k not in copied and not k.endswith("num_batches_tracked")]
    if skipped or missing:
        fail(f"the backbone does not match: {len(skipped)} tensors of no place, {len(missing)} left empty "
             f"(e.g. {(skipped + missing)[:3]})")
    yolo.model.load_state_dict(copied, strict=False)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    torch.save(
        {
            "model": yolo.model.half(),
            "epoch": -1,
            "optimizer": None,
            "best_fitness": None,
            "train_args": {"name": "yolov5n COCO backbone (pretrained_backbone.py)", "model": "yolov5n.yaml"},
            "pretrained_from": {
                "repo": "github.com/ultralytics/yolov5",
                "commit": COMMIT,
                "path": WEIGHTS,
                "sha256": SHA256,
                "licence": "GPL-3.0",
                "dataset": "COCO (80 classes, no deer)",
                "layers_copied": f"0-{HEAD_LAYER - 1} (backbone and neck); the head is new",
                "coco_names": len(names),
            },
        },
        a.out,
    )
    print(f"copied {len(copied)} tensors of layers 0-{HEAD_LAYER - 1} from COCO YOLOv5n; wrote {a.out}")


if __name__ == "__main__":
    main()
