"""Writes tiny ONNX models with known outputs for GUARD's detector tests:
fixtures/models/test/{v8,v5,e2e,bad_rank,two_inputs,v8_batch,slow}.onnx.
Needs the `onnx` package (`.venv/bin/pip install onnx`, then
.venv/bin/python scripts/gen/make_test_models.py).

The v8, v5 and e2e models ignore their image (times zero) and always return
the same head output: two deer boxes, a duplicate and a weak one, in the
YOLOv8 `[1, 4 + 1, N]`, YOLOv5 `[1, N, 5 + 1]` and end-to-end `[1, 300, 6]`
(x1 y1 x2 y2 score class, as YOLOv10/YOLO26 export) layouts, on a 320 x 320
input. v8_batch is v8 with a dynamic batch axis (every item gets the
same boxes), for sliced inference's one run per frame; slow is v8 behind
twenty 32-channel 3 x 3 convolutions of the image (about 18 GFLOP a frame,
their result times zero), a detector slower than the camera.
"""
import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

SIDE = 320
# cx, cy, w, h, score (input pixels)
BOXES = np.array(
    [
        [160.0, 200.0, 16.0, 10.0, 0.9],
        [161.0, 200.5, 16.0, 10.0, 0.6],  # overlaps the first: NMS drops it
        [220.0, 230.0, 14.0, 12.0, 0.75],
        [30.0, 300.0, 10.0, 10.0, 0.05],  # below any sensible threshold
    ],
    dtype=np.float32,
)
# On a 640 x 640 frame from 15 m with the gimbal 60 degrees down, the two
# strong boxes are deer-sized (about 1.5 m) on the ground ahead.


def const_model(out: np.ndarray, path: str, extra_input: bool = False, batch=1, slow: int = 0) -> None:
    inp = helper.make_tensor_value_info("images", TensorProto.FLOAT, [batch, 3, SIDE, SIDE])
    inputs = [inp]
    if extra_input:
        inputs.append(helper.make_tensor_value_info("other", TensorProto.FLOAT, [1]))
    res = helper.make_tensor_value_info("output0", TensorProto.FLOAT, [batch, *out.shape[1:]])
    inits = [
        numpy_helper.from_array(np.array(0.0, dtype=np.float32), "zero"),
        numpy_helper.from_array(out, "head"),
    ]
    nodes = []
    x = "images"
    rng = np.random.default_rng(0)
    for k in range(slow):
        w = rng.normal(0, 0.05, (32, 3 if k == 0 else 32, 3, 3)).astype(np.float32)
        inits.append(numpy_helper.from_array(w, f"w{k}"))
        nodes.append(helper.make_node("Conv", [x, f"w{k}"], [f"c{k}"], pads=[1, 1, 1, 1]))
        x = f"c{k}"
    if batch == 1:
        nodes.append(helper.make_node("ReduceMean", [x], ["m"], keepdims=0))
    else:
        # One mean per batch item, [batch, 1, 1], broadcast over the head.
        inits.append(numpy_helper.from_array(np.array([3], dtype=np.int64), "last"))
        nodes.append(helper.make_node("ReduceMean", [x], ["m4"], axes=[1, 2, 3], keepdims=1))
        nodes.append(helper.make_node("Squeeze", ["m4", "last"], ["m"]))
    nodes += [
        helper.make_node("Mul", ["m", "zero"], ["z"]),
        helper.make_node("Add", ["z", "head"], ["output0"]),
    ]
    g = helper.make_graph(nodes, "guard_test_head", inputs, [res], initializer=inits)
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 17)], producer_name="guard-test")
    m.ir_version = 8
    onnx.checker.check_model(m)
    onnx.save(m, path)


n = 50
v8 = np.zeros((1, 5, n), dtype=np.float32)
# YOLOv5's anchor count at 320 px: 3 x (40^2 + 20^2 + 10^2). A [1, N, 6]
# head with few rows is an end-to-end one.
v5 = np.zeros((1, 6300, 6), dtype=np.float32)
for i, b in enumerate(BOXES):
    k = 7 + i * 9
    v8[0, :, k] = b
    v5[0, k, :5] = b
    v5[0, k, 5] = 1.0  # class score; objectness is b[4]
e2e = np.zeros((1, 300, 6), dtype=np.float32)
for i, (cx, cy, w, h, score) in enumerate(BOXES):
    e2e[0, i] = [cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2, score, 0.0]
const_model(v8, "fixtures/models/test/v8.onnx")
const_model(e2e, "fixtures/models/test/e2e.onnx")
const_model(v5, "fixtures/models/test/v5.onnx")
const_model(np.zeros((1, 5), dtype=np.float32), "fixtures/models/test/bad_rank.onnx")
const_model(v8, "fixtures/models/test/two_inputs.onnx", extra_input=True)
const_model(v8, "fixtures/models/test/v8_batch.onnx", batch="batch")
const_model(v8, "fixtures/models/test/slow.onnx", slow=20)
print("wrote fixtures/models/test/*.onnx")
