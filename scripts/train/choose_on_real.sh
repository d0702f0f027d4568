#!/usr/bin/env bash
# Chooses the detector's checkpoint and input size by mAP@0.5 on the real
# validation set (scripts/eval/real_dataset.py; never the reserved images): each
# checkpoint is exported at each input size, scored with `guard eval`, and
# the best pair is written to out/eval/real-choice/choice.json with every
# score. Ties go to the earlier checkpoint and the smaller input.
#   scripts/train/choose_on_real.sh "CKPT1 CKPT2 ..." "SIZE1 SIZE2 ..."
# CHOICE_DIR writes elsewhere than out/eval/real-choice; HELDOUT="DATASET
# DATASET@SIZE ..." also scores every candidate on each of those held-out
# renders, beside the real score that chooses: at the candidate's size, or
# exported again at SIZE (the patrol's 960 px frames, say). The held-out
# scores never choose. RENDER_VAL=DATASET[@SIZE] (a render of the training
# farm for choices, never trained on: out/datasets/calib-paper-s3) makes the
# choice the best mAP@0.5 there among the candidates at least REAL_MIN
# (0.69, the paper's real figure) on the real set, for a model that must
# do both; where none reaches REAL_MIN, the best on the real set.
set -euo pipefail
cd "$(dirname "$0")/../.."
ckpts=${1:?checkpoints (.pt), space-separated}
sizes=${2:-640}
real=out/datasets/real-cameratrap
[ -f "$real/annotations.json" ] || { echo "$0: $real is missing: run scripts/eval/real_dataset.py" >&2; exit 2; }
[ -x .venv-train/bin/python ] || { echo "$0: run scripts/train/setup_train.sh first" >&2; exit 2; }
cargo build --release --quiet
render_val=${RENDER_VAL:-}
real_min=${REAL_MIN:-0.69}
[[ $real_min =~ ^(0(\.[0-9]+)?|1(\.0+)?)$ ]] || { echo "$0: REAL_MIN=$real_min: must be a number within 0 and 1" >&2; exit 2; }
[[ $render_val != *" "* ]] || { echo "$0: RENDER_VAL=$render_val: one dataset only" >&2; exit 2; }
held="$render_val ${HELDOUT:-}"  # the render validation set, when given, is scored first
for h in $held; do
  what=HELDOUT
  [ "$h" != "$render_val" ] || what=RENDER_VAL
  [ -f "${h%@*}/data.yaml" ] || { echo "$0: $what: ${h%@*}: no data.yaml there" >&2; exit 2; }
  case $h in *@*) [[ ${h##*@} =~ ^[1-9][0-9]*$ ]] || { echo "$0: $what: $h: the size after @ must be a number of pixels" >&2; exit 2; } ;; esac
done
out=${CHOICE_DIR:-out/eval/real-choice}
mkdir -p "$out"
rows=()
k=0
for c in $ckpts; do
  [ -f "$c" ] || { echo "$0: $c: no such checkpoint" >&2; exit 2; }
  for s in $sizes; do
    k=$((k + 1))
    m="$out/cand$k-$s"
    rm -f "$out/cand$k-"*.onnx  # no export of an earlier call's candidate $k
    .venv-train/bin/python scripts/train/train_detector.py --export-from "$c" --export-imgsz "$s" --out "$m" >/dev/null
    ./target/release/guard eval --model "$m.onnx" --data "$real" --out "$m-eval" 2>/dev/null | head -1
    heldout=-
    j=0
    for h in $held; do
      j=$((j + 1))
      hs=$s
      [[ $h != *@* ]] || hs=${h##*@}
      hm="$out/cand$k-$hs"  # one export per size ($m is the candidate's own)
      [ -f "$hm.onnx" ] \
        || .venv-train/bin/python scripts/train/train_detector.py --export-from "$c" --export-imgsz "$hs" --out "$hm" >/dev/null
      ./target/release/guard eval --model "$hm.onnx" --data "${h%@*}" --out "$m-heldout$j" >/dev/null 2>&1
      heldout="$heldout,$m-heldout$j/eval.json"
    done
    rows+=("$c $s $m-eval/eval.json ${heldout#-,}")
  done
done
python3 - "$out/choice.json" "${render_val:+1}" "$real_min" "${rows[@]}" <<'PY'
import json, sys
out, by_render, real_min = sys.argv[1], bool(sys.argv[2]), float(sys.argv[3])
rows = [r.split(" ") for r in sys.argv[4:]]
scores = []
for ckpt, size, ev, held in rows:
    e = json.load(open(ev))
    scores.append({"checkpoint": ckpt, "imgsz": int(size), "map50": e["map50"], "best_f1": e["best_f1"],
                   "best_threshold": e["best_threshold"],
                   "by_light": {l["light"]: l["map50"] for l in e["by_light"]}})
    if held != "-":
        scores[-1]["heldout"] = []
        for path in held.split(","):
            h = json.load(open(path))
            scores[-1]["heldout"].append({"data": h["data"], "imgsz": h["input_px"], "map50": h["map50"],
                                          "by_light": {l["light"]: l["map50"] for l in h["by_light"]}})
if by_render:
    for s in scores:
        s["render_val"] = s["heldout"].pop(0)
chosen_by = "mAP@0.5 on the real validation set (scripts/eval/real_dataset.py)"
both = [s for s in scores if s["map50"] >= real_min] if by_render else []
if both:
    best = max(both, key=lambda s: s["render_val"]["map50"])  # max keeps the first of equals
    chosen_by = (f"mAP@0.5 on the render validation set {best['render_val']['data']}, among the candidates "
                 f"with at least {real_min} on the real validation set (scripts/eval/real_dataset.py)")
else:
    best = max(scores, key=lambda s: s["map50"])
    if by_render:
        chosen_by += f": no candidate reached {real_min} there"
json.dump({"chosen_by": chosen_by, "best": best, "scores": scores}, open(out, "w"), indent=2)
for s in scores:
    also = f"; render validation {s['render_val']['map50']:.3f}" if by_render else ""
    also += "".join(f"; held-out {h['data']} at {h['imgsz']} px {h['map50']:.3f}" for h in s.get("heldout", []))
    print(f"{s['checkpoint']} at {s['imgsz']} px: mAP@0.5 {s['map50']:.3f} {s['by_light']}{also}")
print(f"chosen by {chosen_by}")
print(f"chosen: {best['checkpoint']} at {best['imgsz']} px; written to {out}")
PY
