"""An independent YOLO pipeline on onnxruntime's Python API, for checking
`guard detect`: OpenCV letterbox (INTER_LINEAR, grey 114, Ultralytics'
rounding), the session, decoding of the YOLOv8 `[1, 4 + nc, N]` or YOLOv5
`[1, N, 5 + nc]` head, OpenCV's NMS, boxes mapped back to the image.

    .venv/bin/python scripts/check/ort_reference.py MODEL IMAGE --conf 0.25 --iou 0.7
prints JSON: [{"bbox_px": [x1, y1, x2, y2], "confidence": c, "class": k}, ...]
"""
import argparse
import json

import cv2
import numpy as np
import onnxruntime as ort


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("model")
    ap.add_argument("image")
    ap.add_argument("--conf", type=float, default=0.25)
    ap.add_argument("--iou", type=float, default=0.7)
    a = ap.parse_args()
    so = ort.SessionOptions()
    so.intra_op_num_threads = 2
    sess = ort.InferenceSession(a.model, so, providers=["CPUExecutionProvider"])
    inp = sess.get_inputs()[0]
    side = inp.shape[2] if isinstance(inp.shape[2], int) else 640
    img = cv2.cvtColor(cv2.imread(a.image, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    h, w = img.shape[:2]
    r = min(side / h, side / w)
    nw, nh = int(round(w * r)), int(round(h * r))
    dw, dh = (side - nw) / 2, (side - nh) / 2
    top, left = int(round(dh - 0.1)), int(round(dw - 0.1))
    resized = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_LINEAR) if (nw, nh) != (w, h) else img
    canvas = np.full((side, side, 3), 114, dtype=np.uint8)
    canvas[top : top + nh, left : left + nw] = resized
    x = canvas.astype(np.float32).transpose(2, 0, 1)[None] / 255.0
    out = sess.run(None, {inp.name: x})[0][0]
    if out.shape[0] < out.shape[1]:  # YOLOv8: (4 + nc, N)
        out = out.T
        boxes, scores = out[:, :4], out[:, 4:]
    else:  # YOLOv5: (N, 5 + nc)
        boxes, scores = out[:, :4], out[:, 4:5] * out[:, 5:]
    cls = scores.argmax(1)
    conf = scores.max(1)
    keep = conf >= a.conf
    boxes, conf, cls = boxes[keep], conf[keep], cls[keep]
    xyxy = np.stack([boxes[:, 0] - boxes[:, 2] / 2, boxes[:, 1] - boxes[:, 3] / 2,
                     boxes[:, 0] + boxes[:, 2] / 2, boxes[:, 1] + boxes[:, 3] / 2], 1)
    res = []
    for c in np.unique(cls):
        m = cls == c
        b, s = xyxy[m], conf[m]
        idx = cv2.dnn.NMSBoxes([[float(q[0]), float(q[1]), float(q[2] - q[0]), float(q[3] - q[1])] for q in b],
                               [float(v) for v in s], a.conf, a.iou)
        for i in np.array(idx).flatten():
            q = b[i]
            bb = [(q[0] - left) / r, (q[1] - top) / r, (q[2] - left) / r, (q[3] - top) / r]
            bb = [min(max(bb[0], 0), w), min(max(bb[1], 0), h), min(max(bb[2], 0), w), min(max(bb[3], 0), h)]
            res.append({"bbox_px": [float(v) for v in bb], "confidence": float(s[i]), "class": int(c)})
    res.sort(key=lambda d: -d["confidence"])
    print(json.dumps(res))


if __name__ == "__main__":
    main()
