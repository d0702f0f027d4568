#!/usr/bin/env bash
# Scores what scripts/device_train.sh brought back from a GPU machine, here:
# every kept checkpoint of every variant goes through scripts/choose_on_real.sh
# at IMGSZ (384), scored on the real validation set (scripts/real_dataset.py;
# never the reserved images) and on a held-out render of a farm not used in
# training (Creek Bend's low views, out/datasets/heldout-creek-low-s2, from
# scripts/eval_datasets.sh). Writes out/device/choice/choice.json (the real
# score chooses; out/eval/real-choice, the committed card's, is left alone)
# and prints the ablation table, one row per checkpoint. Choosing a
# checkpoint by the real score is allowed; training on it is not.
#
#   scripts/device_results.sh FOLDER_WITH_THE_TARS [IMGSZ]
set -euo pipefail
cd "$(dirname "$0")/.."
src=${1:?the folder with the f*.tar and summary.json of device_train.sh}
imgsz=${2:-384}
held=out/datasets/heldout-creek-low-s2
fail() { echo "device_results: $*" >&2; exit 2; }
[ -f "$src/summary.json" ] || fail "$src/summary.json: not there (scripts/device_train.sh writes it)"
[ -f "$held/data.yaml" ] || fail "$held is missing: scripts/eval_datasets.sh renders it"
dst=out/device
ckpts=()
for t in "$src"/f*.tar; do
  [ -f "$t" ] || fail "no f*.tar in $src"
  v=$(basename "$t" .tar)
  mkdir -p "$dst/$v"
  tar -xf "$t" -C "$dst/$v"
  ckpts+=("$dst/$v"/*.pt)
done
CHOICE_DIR="$dst/choice" HELDOUT="$held" scripts/choose_on_real.sh "${ckpts[*]}" "$imgsz"
python3 - "$dst/choice/choice.json" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))
print(f"{'checkpoint':40} {'real mAP@0.5':>12} {'held-out render':>16}")
for s in c["scores"]:
    print(f"{s['checkpoint']:40} {s['map50']:12.3f} {s['heldout'][0]['map50']:16.3f}")
PY
