#!/usr/bin/env bash
# Picks the detector's input size for a trained checkpoint: exports it at
# each size, scores each export with `guard eval` on the two sets meant for
# choices (the training render's validation split and the paper's farm
# seed 3), never on the held-out Creek Bend sets, and picks the best mean
# mAP@0.5 of the two. A model trained on 320 px crops of 640 px frames sees
# small deer better when the frame is enlarged a little, and worse when it
# is enlarged a lot; this measures where the turn is.
#   scripts/train/choose_input_size.sh CHECKPOINT.pt [SIZE...]      (default 640 800 960)
# Writes out/models/input-size/deer-SIZE.{onnx,train.json} and
# out/eval/input-size/choice.json (every size's scores and the pick). Then
# export the pick with its training record, and evaluate it:
#   .venv-train/bin/python scripts/train/train_detector.py --export-from CHECKPOINT.pt \
#       --record RUN.train.json --export-imgsz SIZE --out fixtures/models/deer-yolov8n
#   scripts/eval/evaluate_model.sh fixtures/models/deer-yolov8n out/eval/input-size/choice.json
set -euo pipefail
cd "$(dirname "$0")/../.."
[ $# -ge 1 ] || { echo "usage: $0 CHECKPOINT.pt [SIZE...]" >&2; exit 2; }
ckpt=$1; shift
[ -f "$ckpt" ] || { echo "$0: $ckpt: no such checkpoint" >&2; exit 2; }
[ $# -ge 1 ] || set -- 640 800 960
sizes=("$@")
source scripts/eval/eval_datasets.sh
# One evaluation: its summary line, or all it said when it fails.
score() {
  local out=$1; shift
  mkdir -p "$out"
  if ! $g eval "$@" --out "$out" > "$out/eval.log" 2>&1; then
    cat "$out/eval.log" >&2; exit 1
  fi
  grep "images, " "$out/eval.log"
}
for s in "${sizes[@]}"; do
  m=out/models/input-size/deer-$s
  .venv-train/bin/python scripts/train/train_detector.py --export-from "$ckpt" --export-imgsz "$s" --out "$m" >/dev/null
  score "out/eval/input-size/$s/val" --model "$m.onnx" --data out/datasets/train-paper-s1 --split val
  score "out/eval/input-size/$s/calib" --model "$m.onnx" --data out/datasets/calib-paper-s3
done
python3 - "$ckpt" "${sizes[@]}" <<'PY'
import json, sys
ckpt, sizes = sys.argv[1], [int(s) for s in sys.argv[2:]]
rows = []
for s in sizes:
    v = json.load(open(f"out/eval/input-size/{s}/val/eval.json"))
    c = json.load(open(f"out/eval/input-size/{s}/calib/eval.json"))
    rows.append({"input": s, "val_map50": round(v["map50"], 4), "calib_map50": round(c["map50"], 4),
                 "mean_map50": round((v["map50"] + c["map50"]) / 2, 4),
                 "mean_inference_ms": round(c["mean_inference_ms"], 1)})
best = max(rows, key=lambda r: (r["mean_map50"], -r["input"]))  # a tie goes to the cheaper, smaller input
choice = {"checkpoint": ckpt, "chosen_by": "best mean mAP@0.5 of the validation split and the calibration set",
          "chosen": best["input"], "sizes": rows}
json.dump(choice, open("out/eval/input-size/choice.json", "w"), indent=2)
print("input  val mAP50  calib mAP50  mean   ms/image")
for r in rows:
    print(f"{r['input']:5}  {r['val_map50']:9.3f}  {r['calib_map50']:11.3f}  {r['mean_map50']:.3f}  {r['mean_inference_ms']:8.1f}"
          + ("  <- chosen" if r is best else ""))
print(f"chosen: out/models/input-size/deer-{best['input']}.onnx (out/eval/input-size/choice.json)")
PY
