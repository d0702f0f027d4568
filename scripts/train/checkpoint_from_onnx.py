"""Rebuilds a trainable Ultralytics checkpoint from an exported detector,
so training can go on when the run's own `best.pt` is gone (a fresh
checkout holds only the committed ONNX file).

    .venv-train/bin/python scripts/train/checkpoint_from_onnx.py fixtures/models/deer-yolov8n \
        --data out/datasets/train-paper-s1s5-crops320/data.yaml --out out/models/deer-yolov8n-run8.pt

The export fused every convolution with its batch norm. This puts each
fused kernel back as the convolution and gives its batch norm the
statistics that the convolution's output really has on training images
(`--calib-images` of them, at `--imgsz`), with a scale and shift that undo
them: in eval mode the rebuilt network computes exactly what the export
does, and in train mode, where a batch norm uses the batch's own
statistics, about the same. It then checks itself: the rebuilt network
and onnxruntime, on the same validation image at the export's input size, must agree
to `--tolerance`, or nothing is written.

The checkpoint's record is the model card's training record, so the next
run's `.train.json` keeps the whole chain of runs. It never changes the
ONNX file or the card.
"""

import argparse
import datetime
import json
import sys
from copy import deepcopy
from pathlib import Path

import numpy as np


def split_images(data_yaml: Path, split: str):
    """The image files of a split ("train" or "val") of a YOLO data.yaml,
    whose entry may be one folder or a list of them."""
    import yaml

    cfg = yaml.safe_load(data_yaml.read_text())
    root = Path(cfg.get("path") or data_yaml.parent)
    if not root.is_absolute():
        root = data_yaml.parent / root
    dirs = cfg.get(split) or []
    files = []
    for d in dirs if isinstance(dirs, list) else [dirs]:
        d = Path(d) if Path(d).is_absolute() else root / d
        files += sorted(d.glob("*.png")) + sorted(d.glob("*.jpg"))
    return files


def load_images(files, n: int, imgsz: int):
    """N of FILES (picked with a fixed seed), resized to IMGSZ square, as a
    float tensor 0..1 (NCHW, RGB)."""
    import cv2
    import torch

    rng = np.random.default_rng(0)
    batch = []
    for i in rng.choice(len(files), size=n, replace=False):
        img = cv2.imread(str(files[i]), cv2.IMREAD_COLOR)
        if img is None:
            raise SystemExit(f"{files[i]}: not an image")
        img = cv2.resize(img, (imgsz, imgsz), interpolation=cv2.INTER_LINEAR)
        batch.append(img[:, :, ::-1].transpose(2, 0, 1) / 255.0)
    return torch.tensor(np.stack(batch), dtype=torch.float32)


def skeleton(architecture: str, DetectionModel):
    """An untrained network of the export's shape. From a .yaml, one built
    with one class. From a .pt (the checkpoint a run started from), that
    checkpoint's own network with one class: the runs that started from
    scripts/train/pretrained_backbone.py's COCO checkpoint exported a head as
    wide as COCO's 80 classes made it (f2: 80 channels where a one-class
    build has 64) with one-class last convolutions, so this keeps the
    widths and narrows only those."""
    import torch

    if not architecture.endswith(".pt"):
        return DetectionModel(architecture, nc=1, verbose=False)
    ck = torch.load(architecture, map_location="cpu", weights_only=False)
    model = deepcopy(ck.get("ema") or ck["model"]).float()
    head = model.model[-1]
    for branch in head.cv3:
        last = branch[-1]
        if last.out_channels != 1:
            branch[-1] = torch.nn.Conv2d(last.in_channels, 1, 1)
    head.nc, head.no = 1, 1 + head.reg_max * 4
    model.nc = 1
    return model


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", help="the model's path without suffix: MODEL.onnx and its card MODEL.json")
    ap.add_argument("--data", required=True, help="data.yaml of the training set (for the batch-norm statistics)")
    ap.add_argument("--out", required=True, help="the checkpoint to write (.pt)")
    ap.add_argument("--architecture", default="yolov8n.yaml",
                    help="a .yaml, or the .pt the run started from (scripts/train/pretrained_backbone.py's): "
                         "its network, head widths included, with one class")
    ap.add_argument("--calib-images", type=int, default=64)
    ap.add_argument("--imgsz", type=int, default=None, help="default: the card's training imgsz")
    ap.add_argument("--tolerance", type=float, default=1e-3,
                    help="largest difference allowed from onnxruntime, relative to the output's largest value")
    a = ap.parse_args()

    onnx_path, card_path = Path(a.model + ".onnx"), Path(a.model + ".json")
    for p in (onnx_path, card_path, Path(a.data)):
        if not p.is_file():
            print(f"{p}: no such file", file=sys.stderr)
            return 2
    out = Path(a.out)
    if out.suffix != ".pt":
        print(f"--out {out}: must end in .pt", file=sys.stderr)
        return 2
    train_files, val_files = split_images(Path(a.data), "train"), split_images(Path(a.data), "val")
    if len(train_files) < a.calib_images or not val_files:
        print(f"{a.data}: {len(train_files)} training and {len(val_files)} validation images; "
              f"needs {a.calib_images} and 1", file=sys.stderr)
        return 2
    card = json.loads(card_path.read_text())
    record = card.get("training") or {}
    imgsz = a.imgsz or record.get("imgsz") or 640

    sys.path.insert(0, str(Path(__file__).parent))
    from train_detector import offline_env

    offline_env(Path("out/train-runs").resolve() / "config")
    import onnx
    import onnxruntime as ort
    import torch
    from onnx import numpy_helper
    from ultralytics import __version__
    from ultralytics.nn.modules import Conv
    from ultralytics.nn.tasks import DetectionModel

    weights = {i.name: numpy_helper.to_array(i) for i in onnx.load(str(onnx_path)).graph.initializer}
    model = skeleton(a.architecture, DetectionModel)
    fused_keys = deepcopy(model).fuse(verbose=False).state_dict().keys()
    missing = [k for k in fused_keys if k.endswith((".weight", ".bias")) and k not in weights]
    if missing:
        print(f"{onnx_path}: no initializer for {len(missing)} of the fused {a.architecture}'s "
              f"parameters (first: {missing[0]}); is it an export of that architecture with one class?",
              file=sys.stderr)
        return 1

    # Kernels and biases back in place; each Conv's fused bias kept for its batch norm.
    shift = {}
    with torch.no_grad():
        for name, mod in model.named_modules():
            if isinstance(mod, Conv):
                w = torch.from_numpy(weights[f"{name}.conv.weight"].copy())
                if w.shape != mod.conv.weight.shape:
                    print(f"{onnx_path}: {name}.conv.weight is {tuple(w.shape)}, "
                          f"{a.architecture} has {tuple(mod.conv.weight.shape)}", file=sys.stderr)
                    return 1
                mod.conv.weight.copy_(w)
                shift[mod.bn] = torch.from_numpy(weights[f"{name}.conv.bias"].copy())
            elif isinstance(mod, torch.nn.Conv2d) and f"{name}.weight" in weights:
                w = torch.from_numpy(weights[f"{name}.weight"].copy())
                if w.shape != mod.weight.shape:
                    print(f"{onnx_path}: {name}.weight is {tuple(w.shape)}, "
                          f"{a.architecture} has {tuple(mod.weight.shape)}", file=sys.stderr)
                    return 1
                mod.weight.copy_(w)
                if mod.bias is not None:
                    mod.bias.copy_(torch.from_numpy(weights[f"{name}.bias"].copy()))

    # Each batch norm, in the order the forward pass reaches it, gets the
    # statistics of its input on training images, and undoes them.
    def calibrate(bn, args):
        x = args[0]
        mean = x.mean(dim=(0, 2, 3))
        var = x.var(dim=(0, 2, 3), unbiased=False)
        bn.running_mean.copy_(mean)
        bn.running_var.copy_(var)
        bn.weight.data.copy_(torch.sqrt(var + bn.eps))
        bn.bias.data.copy_(shift[bn] + mean)

    model.eval()
    hooks = [bn.register_forward_pre_hook(calibrate) for bn in shift]
    with torch.no_grad():
        model(load_images(train_files, a.calib_images, imgsz))
    for h in hooks:
        h.remove()

    # The check: the rebuilt network against onnxruntime at the export's size.
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    size = sess.get_inputs()[0].shape[-1]
    probe = val_files[0]  # both networks get the same input, so a plain resize will do
    x = load_images([probe], 1, size).numpy()
    want = sess.run(None, {sess.get_inputs()[0].name: x})[0]
    with torch.no_grad():
        got = model(torch.from_numpy(x))[0].numpy()
    diff = float(np.abs(got - want).max() / np.abs(want).max())
    print(f"rebuilt {a.architecture} vs onnxruntime on {probe.name} at {size} px: "
          f"largest difference {diff:.2e} of the output's largest value")
    if got.shape != want.shape or diff > a.tolerance:
        print(f"the rebuilt network does not match {onnx_path} (tolerance {a.tolerance}); nothing written",
              file=sys.stderr)
        return 1

    model.yaml["nc"] = 1
    model.names = {0: "deer"}
    model.args = {"imgsz": imgsz, "single_cls": True, "task": "detect"}
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save(
        {
            "date": datetime.datetime.now().isoformat(),
            "version": __version__,
            "epoch": -1,
            "best_fitness": None,
            "model": model,
            "ema": None,
            "updates": None,
            "optimizer": None,
            "train_args": {"name": f"rebuilt from {onnx_path}", "imgsz": imgsz, "task": "detect"},
            # checkpoint_record (train_detector.py) quotes this as the run it continues.
            "rebuilt_from": {"onnx": str(onnx_path), "training": record},
        },
        out,
    )
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
