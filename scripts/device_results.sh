#!/usr/bin/env bash
# Scores what scripts/device_train.sh brought back from a GPU machine, here:
# every kept checkpoint of every variant is exported at IMGSZ (384) and
# scored with `guard eval` on the real validation set (scripts/real_dataset.py;
# never the reserved images) and on a held-out render of a farm not used in
# training (Creek Bend's low views, out/datasets/heldout-creek-low-s2). Writes
# out/device/results.json and prints one row per checkpoint: the ablation
# table, by freeze level. Choosing a checkpoint by the real score is allowed;
# training on it is not.
#
#   scripts/device_results.sh FOLDER_WITH_THE_TARS [IMGSZ]
set -euo pipefail
cd "$(dirname "$0")/.."
src=${1:?the folder with the f*.tar and summary.json of device_train.sh}
imgsz=${2:-384}
real=out/datasets/real-cameratrap
held=out/datasets/heldout-creek-low-s2
fail() { echo "device_results: $*" >&2; exit 2; }
[ -f "$src/summary.json" ] || fail "$src/summary.json: not there (scripts/device_train.sh writes it)"
[ -f "$real/annotations.json" ] || fail "$real is missing: run scripts/real_dataset.py"
[ -f "$held/data.yaml" ] || fail "$held is missing: ./target/release/guard render dataset --farm fixtures/farms/creek-bend.geojson --out $held ... (docs/real-deer.md)"
[ -x .venv-train/bin/python ] || fail "run scripts/setup_train.sh first"
cargo build --release --quiet
dst=out/device
mkdir -p "$dst"
rows=()
for t in "$src"/f*.tar; do
  [ -f "$t" ] || fail "no f*.tar in $src"
  v=$(basename "$t" .tar)
  mkdir -p "$dst/$v"
  tar -xf "$t" -C "$dst/$v"
  for c in "$dst/$v"/*.pt; do
    m="${c%.pt}-$imgsz"
    .venv-train/bin/python scripts/train_detector.py --export-from "$c" --export-imgsz "$imgsz" --out "$m" >/dev/null
    ./target/release/guard eval --model "$m.onnx" --data "$real" --out "$m-real" >/dev/null
    ./target/release/guard eval --model "$m.onnx" --data "$held" --out "$m-held" >/dev/null
    rows+=("$v $c $m-real/eval.json $m-held/eval.json")
  done
done
python3 - "$dst/results.json" "$src/summary.json" "${rows[@]}" <<'PY'
import json, sys
out, summary = sys.argv[1], json.load(open(sys.argv[2]))
res = []
for row in sys.argv[3:]:
    v, ckpt, real, held = row.split(" ")
    r, h = json.load(open(real)), json.load(open(held))
    res.append({"variant": v, "checkpoint": ckpt, "real_map50": r["map50"],
                "real_by_light": {l["light"]: l["map50"] for l in r["by_light"]},
                "heldout_render_map50": h["map50"]})
json.dump({"device_summary": summary, "checkpoints": res}, open(out, "w"), indent=2)
print(f"{'variant':8} {'checkpoint':28} {'real mAP@0.5':>12} {'held-out render':>16}")
for x in res:
    print(f"{x['variant']:8} {x['checkpoint'].split('/')[-1]:28} {x['real_map50']:12.3f} {x['heldout_render_map50']:16.3f}")
best = max(res, key=lambda x: x["real_map50"])
print(f"best by the real score: {best['checkpoint']} ({best['real_map50']:.3f} real, {best['heldout_render_map50']:.3f} held-out render)")
PY
