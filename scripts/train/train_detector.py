"""Trains GUARD's deer detector from scratch on a dataset rendered by
`guard render dataset`, and exports it to ONNX.

Runs fully offline: no downloaded weights (a starting checkpoint of
scripts/train/pretrained_backbone.py at most), no font or asset downloads, no
pip auto-installs. Needs a Python environment with ultralytics (and torch);
`scripts/train/setup_train.sh` makes one in .venv-train. The test command never
needs this.

    .venv-train/bin/python scripts/train/crop_dataset.py out/datasets/train-paper-s1 out/datasets/train-paper-s1-crops320
    .venv-train/bin/python scripts/train/train_detector.py \
        --data out/datasets/train-paper-s1-crops320/data.yaml --imgsz 320 --epochs 9 \
        --export-imgsz 640 --out fixtures/models/deer-yolov8n

Writes OUT.onnx and OUT.train.json (the settings and Ultralytics' own
validation metrics) next to it.

`--export-from CHECKPOINT` trains nothing: it exports that checkpoint at
`--export-imgsz`, and OUT.train.json is the checkpoint's own record, or
the `--record` given (the .train.json its training wrote) with the new
size. `scripts/train/choose_input_size.sh` uses it to try several input sizes.
"""

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path


def offline_env(config_dir: Path) -> None:
    """Keeps Ultralytics from reaching the network."""
    (config_dir / "Ultralytics").mkdir(parents=True, exist_ok=True)
    font = config_dir / "Ultralytics" / "Arial.ttf"
    if not font.exists():
        for cand in [
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/truetype/dejavu/DejaVuSansMono.ttf",
        ]:
            if os.path.exists(cand):
                shutil.copy(cand, font)
                break
    os.environ["YOLO_CONFIG_DIR"] = str(config_dir)
    os.environ["YOLO_OFFLINE"] = "1"
    os.environ["YOLO_AUTOINSTALL"] = "false"
    os.environ.setdefault("WANDB_DISABLED", "true")


def cpu_bfloat16(model) -> None:
    """Trains `model` with the forward pass in bfloat16 on the CPU (where it
    has AMX or AVX-512 BF16 it runs about twice as fast), on channels-last
    weights, and the loss in float32. Ultralytics' own `amp="bf16"` is for
    CUDA only, and its AMP check downloads a model, so `amp` stays False
    and this patches the trainer's autocast instead. The loss must be
    float32: in bfloat16 a box coordinate near 384 px has a resolution of
    2 px, which would blur the box targets and the label assignment."""
    import torch
    import ultralytics.engine.trainer as trainer
    from ultralytics.utils import loss

    def autocast(enabled, device="cuda"):  # the trainer's call: autocast(self.amp, device=...)
        return torch.amp.autocast("cpu", dtype=torch.bfloat16)

    def as_float(x):
        if isinstance(x, torch.Tensor):
            return x.float()
        if isinstance(x, dict):
            return {k: as_float(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return type(x)(as_float(v) for v in x)
        return x

    detection_loss = loss.v8DetectionLoss.__call__

    def float_loss(self, preds, batch):
        with torch.amp.autocast("cpu", enabled=False):
            return detection_loss(self, as_float(preds), batch)

    trainer.autocast = autocast
    loss.v8DetectionLoss.__call__ = float_loss
    # oneDNN's bfloat16 convolutions are faster on channels-last weights.
    model.add_callback("on_train_start", lambda t: t.model.to(memory_format=torch.channels_last))


def cpu_has_bf16() -> bool:
    """Whether the CPU has bfloat16 arithmetic (AVX-512 BF16 or AMX), as
    /proc/cpuinfo lists it; False where that file cannot be read."""
    try:
        flags = Path("/proc/cpuinfo").read_text().split()
    except OSError:
        return False
    return "avx512_bf16" in flags or "amx_bf16" in flags


def without_polars() -> bool:
    """Lets Ultralytics train where polars is missing (a GPU machine's
    image has torch and OpenCV but not polars, whose wheel is 40 MB): its
    trainer reads results.csv with polars only to store it in the
    checkpoint, and its label plots need it. Returns whether polars was
    missing (then plots are left off)."""
    try:
        import polars  # noqa: F401
        return False
    except ImportError:
        pass
    import csv
    import ultralytics.engine.trainer as trainer

    def read_results_csv(self):
        try:
            with open(self.csv, newline="") as f:
                rows = list(csv.DictReader(f))
        except OSError:
            return {}
        out = {}
        for row in rows:
            for k, v in row.items():
                try:
                    out.setdefault(k.strip(), []).append(float(v))
                except (TypeError, ValueError):
                    out.setdefault(k.strip(), []).append(v)
        return out

    trainer.BaseTrainer.read_results_csv = read_results_csv
    return True


def checkpoint_record(path):
    """What an Ultralytics checkpoint says of the run that wrote it, and of
    the run that run continued (a chain of continued runs)."""
    import torch

    ck = torch.load(path, map_location="cpu", weights_only=False)
    args = ck.get("train_args") or {}
    rec = {
        "checkpoint": str(path),
        "run": args.get("name"),
        "planned_epochs": args.get("epochs"),
        "epoch_saved": ck.get("epoch"),
        "optimizer": args.get("optimizer"),
        "lr0": args.get("lr0"),
        "lrf": args.get("lrf"),
        "data": args.get("data"),
        "imgsz": args.get("imgsz"),
        "best_fitness": ck.get("best_fitness"),
        "metrics": {k: float(v) for k, v in (ck.get("train_metrics") or {}).items()},
    }
    prior = args.get("pretrained")
    if ck.get("pretrained_from"):  # scripts/train/pretrained_backbone.py: COCO layers, a new head
        rec["pretrained_from"] = ck["pretrained_from"]
    if ck.get("rebuilt_from"):  # scripts/train/checkpoint_from_onnx.py: the export's card holds the record
        rec["rebuilt_from_onnx"] = ck["rebuilt_from"]["onnx"]
        rec["continued_from_run"] = ck["rebuilt_from"]["training"]
    elif ck.get("interpolated_from"):  # scripts/train/interpolate_weights.py: a mix of two runs
        mix = ck["interpolated_from"]
        rec["interpolated_from"] = {"method": mix["method"], "alpha": mix["alpha"], "zero_shot": mix["zero_shot"]}
        rec["continued_from_run"] = mix["fine_tuned"]
    elif isinstance(prior, str) and prior.endswith(".pt") and Path(prior).exists():
        rec["continued_from_run"] = checkpoint_record(prior)
    return rec


def pretrained_of(rec):
    """The pretrained weights at the start of a chain of runs, if any."""
    while rec:
        if rec.get("pretrained_from"):
            return rec["pretrained_from"]
        rec = rec.get("continued_from_run")
    return None


def export(yolo, checkpoint, imgsz, out, dynamic=False):
    """Exports a checkpoint to OUT.onnx at a square input size (or, dynamic,
    with the batch and image axes left free); returns OUT. The export runs
    on a copy, so nothing is written beside the checkpoint."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / Path(checkpoint).name
        shutil.copy(checkpoint, copy)
        onnx_path = yolo(str(copy)).export(format="onnx", imgsz=imgsz, opset=17, simplify=True, dynamic=dynamic)
        shutil.move(onnx_path, out.with_suffix(".onnx"))
    return out


def export_only(a) -> int:
    """--export-from: a checkpoint exported at another input size, with its
    own training record."""
    if not a.export_imgsz:
        print("--export-from needs --export-imgsz", file=sys.stderr)
        return 2
    if not Path(a.export_from).is_file():
        print(f"--export-from {a.export_from}: no such checkpoint", file=sys.stderr)
        return 2
    if a.record and not Path(a.record).is_file():
        print(f"--record {a.record}: no such training record", file=sys.stderr)
        return 2
    offline_env(Path(a.run_dir).resolve() / "config")
    from ultralytics import YOLO, settings  # noqa: E402  (after the environment is set)

    settings.update({"sync": False})
    out = export(YOLO, a.export_from, a.export_imgsz, a.out, dynamic=a.dynamic)
    if a.record:
        card = json.loads(Path(a.record).read_text())
        card["export_imgsz"] = a.export_imgsz
        card["reexported_from"] = str(a.export_from)
    else:
        rec = checkpoint_record(a.export_from)
        card = {"exported_from": rec, "export_imgsz": a.export_imgsz, "pretrained": pretrained_of(rec) or False}
    if a.dynamic:
        card["dynamic_axes"] = True
    out.with_suffix(".train.json").write_text(json.dumps(card, indent=2) + "\n")
    size = "batch and image size dynamic" if a.dynamic else f"{a.export_imgsz} x {a.export_imgsz}"
    print(f"wrote {out.with_suffix('.onnx')} ({size})")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", help="data.yaml written by guard render dataset (to train)")
    ap.add_argument("--model", default="yolov8n.yaml", help="architecture (a .yaml: trained from scratch)")
    ap.add_argument("--imgsz", type=int, default=320)
    ap.add_argument("--epochs", type=int, default=60)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1,
                    help="torch CPU threads (Ultralytics would use one fewer than the cores)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--bf16", action="store_true",
                    help="on the CPU: forward pass in bfloat16, loss in float32 (about 2x faster with AMX)")
    ap.add_argument("--transfer-aug", action="store_true",
                    help="camera effects on every training image (scripts/train/transfer_aug.py: grey, blur, "
                         "noise, white balance, vignetting, JPEG, cut-outs), for renders to carry over to photos")
    ap.add_argument("--freeze", type=int, default=0,
                    help="keep the first N layers as they start (Ultralytics' freeze: weights and batch-norm "
                         "statistics): with "
                         "scripts/train/pretrained_backbone.py's weights, 10 keeps the backbone's real-photo features")
    ap.add_argument("--close-mosaic", type=int, default=3, help="last epochs without mosaic")
    ap.add_argument("--mosaic", type=float, default=0.5, help="probability of mosaic augmentation")
    ap.add_argument("--nbs", type=int, default=16, help="nominal batch: = --batch means a step every batch")
    ap.add_argument("--warmup-epochs", type=float, default=1.0)
    ap.add_argument("--scale", type=float, default=0.3, help="random scale augmentation, +-")
    ap.add_argument("--export-imgsz", type=int, default=None,
                    help="export at this input size (default --imgsz); larger when trained on crops")
    ap.add_argument("--out", required=True, help="output path without extension")
    ap.add_argument("--cache", default="ram", choices=["ram", "disk", "none"],
                    help="Ultralytics' image cache (none: read each epoch, cheaper for short runs on many cores)")
    ap.add_argument("--no-export", action="store_true",
                    help="write the training record but no ONNX (scripts/device/device_train.sh exports back here)")
    ap.add_argument("--run-dir", default="out/train-runs")
    ap.add_argument("--save-period", type=int, default=-1,
                    help="also keep the weights of every N-th epoch (weights/epochN.pt), for "
                         "scripts/train/choose_on_real.sh to pick one by its real validation score")
    ap.add_argument("--optimizer", default="auto", help="auto, SGD, AdamW, ...")
    ap.add_argument("--lr0", type=float, default=0.01, help="initial learning rate (ignored by optimizer auto)")
    ap.add_argument("--lrf", type=float, default=0.01, help="final learning rate as a fraction of lr0")
    ap.add_argument("--continue-from", default=None,
                    help="a checkpoint (.pt) of an earlier run of this script to train further")
    ap.add_argument("--export-from", default=None,
                    help="train nothing: export this checkpoint (.pt) at --export-imgsz")
    ap.add_argument("--dynamic", action="store_true",
                    help="with --export-from: leave the batch and image axes dynamic (for "
                         "scripts/bench/time_batching.py; guard runs fixed-size exports)")
    ap.add_argument("--record", default=None,
                    help="with --export-from: the .train.json its training wrote, kept as the record")
    a = ap.parse_args()
    if a.export_from:
        return export_only(a)
    if a.dynamic or a.record:
        print("--dynamic and --record go with --export-from", file=sys.stderr)
        return 2
    if a.threads < 1:
        print(f"--threads {a.threads}: must be at least 1", file=sys.stderr)
        return 2
    if a.bf16 and a.device != "cpu":
        print("--bf16 is for --device cpu", file=sys.stderr)
        return 2
    if a.bf16 and not cpu_has_bf16():
        print("train_detector: warning: --bf16 on a CPU without bfloat16 instructions (avx512_bf16 or "
              "amx_bf16 in /proc/cpuinfo): torch emulates it, about 8x (head only) to 11x (every layer) "
              "slower than float32 on a 2-core AMD EPYC (2026-12-17); leave --bf16 off here",
              file=sys.stderr)
    if not a.data:
        print("--data is needed to train (or --export-from to export a checkpoint)", file=sys.stderr)
        return 2
    if not a.model.endswith(".yaml") and not a.continue_from:
        print("--model must be an architecture .yaml: no pretrained weights here", file=sys.stderr)
        return 2
    offline_env(Path(a.run_dir).resolve() / "config")
    from ultralytics import YOLO, settings  # noqa: E402  (after the environment is set)

    settings.update({"sync": False})
    # Ultralytics sets torch to one thread fewer than the cores when it
    # picks the CPU (so one thread on two cores) and runs the data loading
    # in the main thread there: on this machine half of it stood idle.
    import ultralytics.utils.torch_utils as torch_utils  # noqa: E402

    torch_utils.NUM_THREADS = a.threads
    no_polars = without_polars()
    started = time.time()
    model = YOLO(a.continue_from or a.model)
    if a.transfer_aug:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import transfer_aug  # noqa: E402

        transfer_aug.install()
    if a.bf16:
        cpu_bfloat16(model)
    results = model.train(
        data=str(Path(a.data).resolve()),
        imgsz=a.imgsz,
        epochs=a.epochs,
        batch=a.batch,
        seed=a.seed,
        deterministic=True,
        workers=a.workers,
        device=a.device,
        # Never downloaded weights; an earlier checkpoint of this script's
        # own training when continuing.
        pretrained=a.continue_from or False,
        # Ultralytics' mixed-precision check downloads a model: off (a GPU
        # trains this small network fast enough in float32; the CPU's
        # bfloat16 comes from --bf16 instead).
        amp=False,
        plots=not no_polars,
        project=str(Path(a.run_dir).resolve()),
        name=Path(a.out).name,
        # Never over an earlier run: its weights may be all that is left of it.
        exist_ok=False,
        single_cls=True,
        close_mosaic=a.close_mosaic,
        mosaic=a.mosaic,
        nbs=a.nbs,
        warmup_epochs=a.warmup_epochs,
        scale=a.scale,
        freeze=a.freeze or None,
        optimizer=a.optimizer,
        lr0=a.lr0,
        lrf=a.lrf,
        cache=False if a.cache == "none" else a.cache,
        save_period=a.save_period,
        verbose=False,
    )
    trained_s = time.time() - started
    best = Path(results.save_dir) / "weights" / "best.pt"
    export_imgsz = a.export_imgsz or a.imgsz
    if a.no_export:
        out = Path(a.out)
        out.parent.mkdir(parents=True, exist_ok=True)
    else:
        out = export(YOLO, best, export_imgsz, a.out)
    metrics = {k: float(v) for k, v in results.results_dict.items()}
    card = {
        "architecture": a.model,
        "continued_from": a.continue_from,
        "optimizer": a.optimizer,
        "lr0": a.lr0,
        "lrf": a.lrf,
        "pretrained": False,
        "data": str(a.data),
        "imgsz": a.imgsz,
        "export_imgsz": export_imgsz,
        "scale": a.scale,
        "epochs": a.epochs,
        "batch": a.batch,
        "threads": a.threads,
        "bf16": a.bf16,
        "freeze": a.freeze,
        "transfer_aug": transfer_aug.P if a.transfer_aug else False,
        "seed": a.seed,
        "device": a.device,
        "cache": a.cache,
        "close_mosaic": a.close_mosaic,
        "mosaic": a.mosaic,
        "nbs": a.nbs,
        "warmup_epochs": a.warmup_epochs,
        "save_period": a.save_period,
        "train_seconds": round(trained_s, 1),
        "ultralytics_val_metrics": metrics,
    }
    if a.continue_from:
        card["continued_from_run"] = checkpoint_record(a.continue_from)
        card["pretrained"] = pretrained_of(card["continued_from_run"]) or False
    out.with_suffix(".train.json").write_text(json.dumps(card, indent=2) + "\n")
    print(json.dumps(card, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
