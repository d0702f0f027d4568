#!/usr/bin/env bash
# Scores what scripts/device/device_train.sh brought back from a GPU machine, here:
# every kept checkpoint of every variant goes through scripts/train/choose_on_real.sh
# at IMGSZ (384), scored on the real validation set (scripts/eval/real_dataset.py;
# never the reserved images) and on a held-out render of a farm not used in
# training (Creek Bend's low views, out/datasets/heldout-creek-low-s2, from
# scripts/eval/eval_datasets.sh) and on its drone render at 960 px. The
# checkpoints of a w variant (trained on from f2) are also mixed with f2 at
# each of ALPHAS (0.25 0.5; scripts/train/interpolate_weights.py) and scored
# beside them. Writes out/device/choice/choice.json (the choice: the best
# render validation score, paper farm seed 3, among the candidates with at
# least 0.69 on the real set; out/eval/real-choice, the committed card's,
# is left alone) and prints the ablation table, one row per checkpoint.
# Choosing a checkpoint by the real score is allowed; training on it is not.
#
#   scripts/device/device_results.sh FOLDER_WITH_THE_TARS [IMGSZ]
set -euo pipefail
cd "$(dirname "$0")/../.."
src=${1:?the folder with the f*.tar and summary.json of device_train.sh}
imgsz=${2:-384}
alphas=${ALPHAS:-0.25 0.5}
fail() { echo "device_results: $*" >&2; exit 2; }
[ -f "$src/summary.json" ] || fail "$src/summary.json: not there (scripts/device/device_train.sh writes it)"
for d in heldout-creek-low-s2 heldout-creek-s2 calib-paper-s3; do
  [ -f "out/datasets/$d/data.yaml" ] || fail "out/datasets/$d is missing: scripts/eval/eval_datasets.sh renders it"
done
dst=out/device
ckpts=()
for t in "$src"/f*.tar; do
  [ -f "$t" ] || fail "no f*.tar in $src"
  v=$(basename "$t" .tar)
  rm -rf "${dst:?}/$v"  # no mixes of an earlier call among the checkpoints
  mkdir -p "$dst/$v"
  tar -xf "$t" -C "$dst/$v"
  ckpts+=("$dst/$v"/*.pt)
  if [[ $v == fw* ]]; then
    [ -f .device/f2.pt ] || fail "$v was trained on from f2, and .device/f2.pt (scripts/device/device_prepare.sh) is gone"
    for c in "$dst/$v"/*.pt; do
      # shellcheck disable=SC2086
      .venv-train/bin/python scripts/train/interpolate_weights.py .device/f2.pt "$c" --alpha $alphas --out "${c%.pt}-wise" >/dev/null
      ckpts+=("${c%.pt}"-wise-a*.pt)
    done
  fi
done
CHOICE_DIR="$dst/choice" RENDER_VAL=out/datasets/calib-paper-s3@960 \
  HELDOUT="out/datasets/heldout-creek-low-s2 out/datasets/heldout-creek-s2@960" \
  scripts/train/choose_on_real.sh "${ckpts[*]}" "$imgsz"
python3 - "$dst/choice/choice.json" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))
print(f"{'checkpoint':48} {'real mAP@0.5':>12} {'render val':>10} {'Creek Bend low':>14} {'Creek Bend drone':>16}")
for s in c["scores"]:
    low, drone = s["heldout"]
    print(f"{s['checkpoint']:48} {s['map50']:12.3f} {s['render_val']['map50']:10.3f} {low['map50']:14.3f} {drone['map50']:16.3f}")
print(f"chosen: {c['best']['checkpoint']} ({c['chosen_by']})")
PY
