#!/usr/bin/env python3
"""Does a batch of frames pay? Times ONNX Runtime on one batch of N frames
against N single frames, on a model exported with a dynamic batch axis
(`.venv-train/bin/python scripts/train/train_detector.py --export-from best.pt
--export-imgsz 800 --dynamic --out out/models/dynamic`; the image size is
then dynamic too, and `--side` gives it), with the detector's settings:
intra-op threads as given, one inter-op thread.

Prints the median of each over several rounds and their ratio. It only
measures; it never writes anything.

    .venv/bin/python scripts/bench/time_batching.py MODEL.onnx [--side 800] [--batch 4] [--threads 2] [--rounds 8]
"""
import argparse
import sys
import time

import numpy as np
import onnxruntime as ort


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("--side", type=int, default=800, help="image side where the model's is dynamic")
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=8)
    a = ap.parse_args()
    if a.batch < 2 or a.threads < 1 or a.rounds < 1 or not 32 <= a.side <= 4096:
        print("--batch must be at least 2, --threads and --rounds at least 1, --side 32 to 4096",
              file=sys.stderr)
        return 2
    so = ort.SessionOptions()
    so.intra_op_num_threads = a.threads
    so.inter_op_num_threads = 1
    try:
        s = ort.InferenceSession(a.model, so, providers=["CPUExecutionProvider"])
    except Exception as e:  # onnxruntime raises several types
        print(f"{a.model}: {e}", file=sys.stderr)
        return 1
    inp = s.get_inputs()[0]
    shape = inp.shape
    if len(shape) != 4 or isinstance(shape[0], int):
        print(f"{a.model}: input {inp.name} is {shape}; export it with a dynamic batch axis "
              "(scripts/train/train_detector.py --export-from CKPT --export-imgsz S --dynamic)",
              file=sys.stderr)
        return 2
    side = shape[2] if isinstance(shape[2], int) else a.side
    rng = np.random.default_rng(0)
    one = rng.random((1, 3, side, side), dtype=np.float32)
    many = rng.random((a.batch, 3, side, side), dtype=np.float32)
    for _ in range(2):  # warm up both shapes
        s.run(None, {inp.name: one})
        s.run(None, {inp.name: many})
    singles, batched = [], []
    for _ in range(a.rounds):  # interleaved, so drift in the machine hits both
        t = time.perf_counter()
        for _ in range(a.batch):
            s.run(None, {inp.name: one})
        singles.append(time.perf_counter() - t)
        t = time.perf_counter()
        s.run(None, {inp.name: many})
        batched.append(time.perf_counter() - t)
    a1, ab = float(np.median(singles)), float(np.median(batched))
    print(f"{side} px, {a.threads} threads: {a.batch} single frames {a1 * 1000:.1f} ms, "
          f"one batch of {a.batch} {ab * 1000:.1f} ms; the batch is {a1 / ab:.3f}x as fast")
    return 0


if __name__ == "__main__":
    sys.exit(main())
