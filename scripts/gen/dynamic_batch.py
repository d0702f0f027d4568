"""A copy of a YOLO ONNX export whose batch axis is dynamic, so that
`guard`'s sliced inference runs a frame's tiles in one ONNX Runtime call.

Ultralytics' fixed-shape exports reshape with a literal batch of 1; each
such Reshape's leading 1 becomes 0 (ONNX: "copy this dimension from the
input"), and the input's and outputs' batch dimension is named `batch`.
The weights are untouched. The copy is checked with onnxruntime before it
is written: at batch 1 it must give the original's output exactly, and at
batch 3 each item must give what it gives alone.

    .venv/bin/pip install onnx      # once
    .venv/bin/python scripts/gen/dynamic_batch.py MODEL.onnx OUT.onnx
"""

import argparse
import sys

import numpy as np
import onnx
import onnxruntime as ort
from onnx import numpy_helper


def shape_tensor(graph, name):
    """The initializer or Constant node that holds `name`, and its array."""
    for i in graph.initializer:
        if i.name == name:
            return i, numpy_helper.to_array(i)
    for n in graph.node:
        if n.op_type == "Constant" and n.output[0] == name:
            return n.attribute[0].t, numpy_helper.to_array(n.attribute[0].t)
    return None, None


def make_dynamic(model):
    g = model.graph
    patched = 0
    for n in g.node:
        if n.op_type != "Reshape":
            continue
        holder, shape = shape_tensor(g, n.input[1])
        if holder is None:
            raise SystemExit(f"Reshape {n.name}: its shape is computed, not a constant; cannot patch")
        if shape.ndim == 1 and shape.size > 0 and shape[0] == 1:
            new = shape.copy()
            new[0] = 0
            holder.CopyFrom(numpy_helper.from_array(new.astype(shape.dtype), holder.name))
            patched += 1
    # Shapes inferred at export name a batch of 1: let ONNX Runtime infer again.
    del g.value_info[:]
    for v in list(g.input) + list(g.output):
        dims = v.type.tensor_type.shape.dim
        if dims and dims[0].HasField("dim_value") and dims[0].dim_value != 1:
            raise SystemExit(f"{v.name}: batch dimension is {dims[0].dim_value}, expected 1")
        dims[0].ClearField("dim_value")
        dims[0].dim_param = "batch"
    return patched


def run(path_or_bytes, x):
    s = ort.InferenceSession(path_or_bytes, providers=["CPUExecutionProvider"])
    return s.run(None, {s.get_inputs()[0].name: x})[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model")
    ap.add_argument("out")
    a = ap.parse_args()
    model = onnx.load(a.model)
    dims = model.graph.input[0].type.tensor_type.shape.dim
    side = [d.dim_value for d in dims][2:]
    patched = make_dynamic(model)
    onnx.checker.check_model(model)
    data = model.SerializeToString()
    rng = np.random.default_rng(0)
    x = rng.random((3, 3, *side), dtype=np.float32)
    ref = np.concatenate([run(a.model, x[k : k + 1]) for k in range(3)])
    one = run(data, x[:1])
    many = run(data, x)
    if not np.array_equal(one, ref[:1]):
        sys.exit(f"batch 1 differs from the original by {np.abs(one - ref[:1]).max()}")
    worst = float(np.abs(many - ref).max())
    if worst > 1e-3:
        sys.exit(f"a batch of 3 differs from three single runs by {worst}")
    with open(a.out, "wb") as f:
        f.write(data)
    print(f"{a.out}: batch axis dynamic ({patched} reshapes patched); batch 1 identical, "
          f"a batch of 3 within {worst:.2e} of single runs")


if __name__ == "__main__":
    main()
