"""An INT8 copy of a detector: onnxruntime's static quantization (QDQ,
per-channel weights, activations calibrated on rendered frames), for a
drone computer where FP32 is too slow.

The calibration frames are renders only (never real photos: they are for
measuring), cut and letterboxed as `guard` runs the model: with --tile PX
the frames are cut into PX tiles as the card's sliced inference does, so
the activations seen in calibration are those seen in flight. The head
(the last Concat, Sigmoid and the box decoding after it) stays in float:
quantizing the scores and the decoded boxes costs mAP for no speed.

    .venv/bin/pip install onnx      # once
    .venv/bin/python scripts/train/quantize_int8.py MODEL.onnx OUT.onnx \\
        --frames out/datasets/calib-paper-s3/images --n 64 --tile 384

Prints the size of each file; score the copy with `guard eval` (its card
beside it: copy MODEL.json to OUT.json) and time it with `cargo bench
--bench detector`.
"""

import argparse
import os
import random
import sys
from pathlib import Path

import numpy as np
import onnx
from onnxruntime.quantization import (CalibrationDataReader, CalibrationMethod, QuantFormat, QuantType,
                                      quantize_static)
from onnxruntime.quantization.shape_inference import quant_pre_process
import cv2


def letterbox(img, side):
    """Ultralytics' letterbox of an RGB array: keep the aspect, grey 114
    around, 0..1, CHW."""
    h, w = img.shape[:2]
    r = min(side / w, side / h)
    nw, nh = round(w * r), round(h * r)
    canvas = np.full((side, side, 3), 114, np.uint8)
    x, y = round((side - nw) / 2 - 0.1), round((side - nh) / 2 - 0.1)
    canvas[y : y + nh, x : x + nw] = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_LINEAR)
    return canvas.astype(np.float32).transpose(2, 0, 1) / 255.0


def views(img, tile, overlap=0.2):
    """The whole frame, then its tiles (as guard_core::vision::tiles cuts them)."""
    out = [img]
    h, w = img.shape[:2]
    if not tile or (w <= tile and h <= tile):
        return out
    step = max(1, round(tile * (1 - overlap)))

    def starts(n):
        if n <= tile:
            return [0]
        return sorted(set(list(range(0, n - tile, step)) + [n - tile]))

    for y in starts(h):
        for x in starts(w):
            out.append(img[y : y + min(tile, h), x : x + min(tile, w)])
    return out


class Frames(CalibrationDataReader):
    def __init__(self, files, name, side, tile, batch):
        self.items = []
        for f in files:
            img = cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2RGB)
            for v in views(img, tile):
                self.items.append(letterbox(v, side))
        self.name, self.batch, self.k = name, batch, 0

    def get_next(self):
        if self.k >= len(self.items):
            return None
        x = np.stack(self.items[self.k : self.k + self.batch])
        self.k += self.batch
        return {self.name: x}


def head_nodes(model):
    """The detection head's decoding (the module of the graph's last node,
    less its convolution branches cv2 and cv3): kept in float."""
    g = model.graph
    last = g.node[-1].name
    parts = last.split("/")
    if len(parts) < 3:
        return []
    prefix = "/".join(parts[:2]) + "/"
    return [n.name for n in g.node if n.name.startswith(prefix) and "/cv2" not in n.name and "/cv3" not in n.name]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model")
    ap.add_argument("out")
    ap.add_argument("--frames", required=True, type=Path, help="a folder of rendered frames (PNG or JPEG)")
    ap.add_argument("--n", type=int, default=64, help="frames to calibrate on, drawn with --seed")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tile", type=int, default=0, help="cut frames into tiles of this many pixels, as the card does")
    a = ap.parse_args()
    files = sorted(p for p in a.frames.rglob("*") if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
    if not files:
        sys.exit(f"--frames {a.frames}: no PNG or JPEG frames there")
    random.Random(a.seed).shuffle(files)
    files = files[: a.n]
    model = onnx.load(a.model)
    inp = model.graph.input[0]
    dims = inp.type.tensor_type.shape.dim
    side = dims[2].dim_value
    dynamic = not dims[0].HasField("dim_value")
    pre = a.out + ".pre.onnx"
    quant_pre_process(a.model, pre, skip_symbolic_shape=True)
    reader = Frames(files, inp.name, side, a.tile, 8 if dynamic else 1)
    print(f"calibrating on {len(reader.items)} views of {len(files)} frames ({side} px input)")
    quantize_static(
        pre,
        a.out,
        reader,
        quant_format=QuantFormat.QDQ,
        per_channel=True,
        weight_type=QuantType.QInt8,
        activation_type=QuantType.QUInt8,
        calibrate_method=CalibrationMethod.MinMax,
        nodes_to_exclude=head_nodes(model),
    )
    os.remove(pre)
    for p in (a.model, a.out):
        print(f"{p}: {os.path.getsize(p) / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
