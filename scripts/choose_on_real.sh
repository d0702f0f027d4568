#!/usr/bin/env bash
# Chooses the detector's checkpoint and input size by mAP@0.5 on the real
# validation set (scripts/real_dataset.py; never the reserved images): each
# checkpoint is exported at each input size, scored with `guard eval`, and
# the best pair is written to out/eval/real-choice/choice.json with every
# score. Ties go to the earlier checkpoint and the smaller input.
#   scripts/choose_on_real.sh "CKPT1 CKPT2 ..." "SIZE1 SIZE2 ..."
# CHOICE_DIR writes elsewhere than out/eval/real-choice; HELDOUT=DATASET also
# scores every candidate there (a held-out render), beside the real score
# that chooses.
set -euo pipefail
cd "$(dirname "$0")/.."
ckpts=${1:?checkpoints (.pt), space-separated}
sizes=${2:-640}
real=out/datasets/real-cameratrap
[ -f "$real/annotations.json" ] || { echo "$0: $real is missing: run scripts/real_dataset.py" >&2; exit 2; }
[ -x .venv-train/bin/python ] || { echo "$0: run scripts/setup_train.sh first" >&2; exit 2; }
cargo build --release --quiet
held=${HELDOUT:-}
[ -z "$held" ] || [ -f "$held/data.yaml" ] || { echo "$0: HELDOUT=$held: no data.yaml there" >&2; exit 2; }
out=${CHOICE_DIR:-out/eval/real-choice}
mkdir -p "$out"
rows=()
k=0
for c in $ckpts; do
  [ -f "$c" ] || { echo "$0: $c: no such checkpoint" >&2; exit 2; }
  for s in $sizes; do
    k=$((k + 1))
    m="$out/cand$k-$s"
    .venv-train/bin/python scripts/train_detector.py --export-from "$c" --export-imgsz "$s" --out "$m" >/dev/null
    ./target/release/guard eval --model "$m.onnx" --data "$real" --out "$m-eval" 2>/dev/null | head -1
    heldout=-
    if [ -n "$held" ]; then
      ./target/release/guard eval --model "$m.onnx" --data "$held" --out "$m-heldout" >/dev/null 2>&1
      heldout="$m-heldout/eval.json"
    fi
    rows+=("$c $s $m-eval/eval.json $heldout")
  done
done
python3 - "$out/choice.json" "${rows[@]}" <<'PY'
import json, sys
out, rows = sys.argv[1], [r.split(" ") for r in sys.argv[2:]]
scores = []
for ckpt, size, ev, held in rows:
    e = json.load(open(ev))
    scores.append({"checkpoint": ckpt, "imgsz": int(size), "map50": e["map50"], "best_f1": e["best_f1"],
                   "best_threshold": e["best_threshold"],
                   "by_light": {l["light"]: l["map50"] for l in e["by_light"]}})
    if held != "-":
        h = json.load(open(held))
        scores[-1]["heldout"] = {"data": h["data"], "map50": h["map50"]}
best = max(scores, key=lambda s: s["map50"])  # max keeps the first of equals
json.dump({"chosen_by": "mAP@0.5 on the real validation set (scripts/real_dataset.py)",
           "best": best, "scores": scores}, open(out, "w"), indent=2)
for s in scores:
    also = f"; held-out {s['heldout']['map50']:.3f}" if "heldout" in s else ""
    print(f"{s['checkpoint']} at {s['imgsz']} px: mAP@0.5 {s['map50']:.3f} {s['by_light']}{also}")
print(f"chosen: {best['checkpoint']} at {best['imgsz']} px; written to {out}")
PY
