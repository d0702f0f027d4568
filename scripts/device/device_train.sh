#!/usr/bin/env bash
# The detector's training at scale, as one prepared run of under 10 minutes
# on a GPU machine (the device tool: command `scripts/device/device_train.sh`,
# carry [".device"] made by scripts/device/device_prepare.sh, timeout_s 600). It
# renders the training set there from the paper farm only
# (scripts/train/render_training_set.sh, JOBS at once), then trains one model per
# variant from the COCO backbone and neck (scripts/train/pretrained_backbone.py),
# each for a share of the time left, and writes to $OUT, for
# scripts/device/device_results.sh to score here on the real validation set (which
# never leaves this machine and trains nothing):
#
#   $OUT/VARIANT.tar     the last epochs' weights (optimizer stripped, about 5.5 MB each), as many as fit 15 MiB (two)
#   $OUT/summary.json    per variant: settings, epochs done, seconds, Ultralytics' render validation
#   $OUT/device_train.log
#
# The variants are the ablation: FREEZE levels from the COCO backbone (24: only
# the head learns, as f2; 10: the neck learns too; 0: everything), and wFREEZE
# from f2 (.device/f2.pt; w0: every layer, at lr 0.0005 without warm-up, as
# ft1 of docs/real-deer.md), whose epochs device_results.sh mixes with f2
# (scripts/train/interpolate_weights.py). Everything
# here also runs on a CPU, small, for a check of the script itself:
#   DEVICE=cpu PYTHON=.venv-train/bin/python OUT=/tmp/dev SIZES="20 20 20 20 10" EPOCHS=2 \
#     VARIANTS="24 10" BUDGET_S=400 WORKERS=2 BATCH=8 JOBS=2 scripts/device/device_train.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${OUT:?set OUT: the folder the results go to}
dev=${DEVICE_DIR:-.device}
device=${DEVICE:-0}
py=${PYTHON:-python3}
variants=${VARIANTS:-24 0 w0}
epochs=${EPOCHS:-30}
imgsz=${IMGSZ:-384}
batch=${BATCH:-64}
workers=${WORKERS:-12}
# GROUND OBLIQUE NEAR_GROUND DRONE_S1 DRONE_S5: render_training_set.sh's counts
sizes=${SIZES:-3000 1500 2500 1200 600}
budget_s=${BUDGET_S:-540}
start=$(date +%s)
mkdir -p "$out"
log() { echo "[$(date +%T)] $*" | tee -a "$out/device_train.log"; }
fail() { log "device_train: $*"; exit 2; }
[ -x "$dev/guard" ] && [ -f "$dev/backbone.pt" ] || fail "$dev/guard or $dev/backbone.pt missing: run scripts/device/device_prepare.sh here first"
for v in $variants; do
  [[ $v =~ ^w?[0-9]+$ ]] || fail "VARIANTS: $v: a freeze level (24), or w and one (w0: from f2)"
  [[ $v != w* ]] || [ -f "$dev/f2.pt" ] || fail "VARIANTS: $v starts from f2, and $dev/f2.pt is missing (scripts/device/device_prepare.sh says why)"
done

# The Vulkan loader for the renderer, on the machine's NVIDIA driver.
if [ "$device" != cpu ] && ! ldconfig -p | grep -q libvulkan.so.1; then
  for f in "$dev"/gl/*.deb; do dpkg -x "$f" /; done
  ldconfig
fi
icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
[ "$device" = cpu ] || [ ! -f "$icd" ] || export VK_DRIVER_FILES=$icd
# Ultralytics from the carried wheels where the Python has none.
if ! "$py" -c "import ultralytics" 2>/dev/null; then
  "$py" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/guard-site "$dev"/whl/*.whl
  export PYTHONPATH=/tmp/guard-site${PYTHONPATH:+:$PYTHONPATH}
fi
"$py" -c "import ultralytics, torch; print('ultralytics', ultralytics.__version__, 'torch', torch.__version__, 'cuda', torch.cuda.is_available())" | tee -a "$out/device_train.log"
[ "$device" = cpu ] || "$py" -c "import torch; assert torch.cuda.is_available()" || fail "torch sees no GPU"

data=${DATASETS:-/tmp/guard-datasets}
log "rendering the training set ($sizes) into $data"
# shellcheck disable=SC2086
GUARD_BIN="$dev/guard" PYTHON="$py" DATASETS="$data" JOBS=${JOBS:-5} scripts/train/render_training_set.sh $sizes \
  >>"$out/device_train.log" 2>&1 || fail "rendering failed (the log's end says why)"
log "rendered: $(find "$data" -name '*.png' | wc -l) images"

runs=/tmp/guard-runs
rm -rf "$runs"
n=$(echo "$variants" | wc -w)
k=0
for v in $variants; do
  k=$((k + 1))
  left=$(( budget_s - ($(date +%s) - start) ))
  share=$(( left / (n - k + 1) - 20 ))
  [ "$share" -gt 30 ] || { log "variant $v: no time left"; continue; }
  log "variant $v: training for at most $share s"
  from=$dev/backbone.pt lr0=0.001 warmup=0.5
  [[ $v != w* ]] || { from=$dev/f2.pt lr0=0.0005 warmup=0; }
  # Stopped at its share, a run still leaves its epochs' weights.
  timeout -s INT "$share" "$py" scripts/train/train_detector.py --data "$data/train-mixed/data.yaml" \
    --continue-from "$from" --model "$from" --imgsz "$imgsz" --epochs "$epochs" \
    --batch "$batch" --workers "$workers" --device "$device" --transfer-aug --freeze "${v#w}" \
    --optimizer AdamW --lr0 "$lr0" --lrf 0.1 --warmup-epochs "$warmup" --close-mosaic 2 --mosaic 0.5 \
    --nbs "$batch" --scale 0.5 --save-period 1 --cache none --no-export --run-dir "$runs" --out "/tmp/guard-models/f$v" \
    >>"$out/device_train.log" 2>&1 || log "variant $v: ended early (exit $?), keeping its epochs"
done

log "packing"
"$py" - "$runs" "$out" "$variants" "$sizes" "$imgsz" "$batch" "$epochs" <<'PY'
import csv, json, sys, tarfile, tempfile
from pathlib import Path
runs, out, variants, sizes, imgsz, batch, epochs = sys.argv[1:]
from ultralytics.utils.torch_utils import strip_optimizer
summary = {"sizes": sizes, "imgsz": int(imgsz), "batch": int(batch), "planned_epochs": int(epochs), "variants": {}}
for v in variants.split():
    run = Path(runs) / f"f{v}"
    w = run / "weights"
    eps = sorted(w.glob("epoch*.pt"), key=lambda p: int(p.stem[5:])) if w.is_dir() else []
    rows = list(csv.DictReader(open(run / "results.csv"))) if (run / "results.csv").is_file() else []
    rows = [{k.strip(): val for k, val in r.items()} for r in rows]
    kept = []
    with tempfile.TemporaryDirectory() as tmp:
        total = 0
        for p in reversed(eps):
            q = Path(tmp) / f"f{v}-{p.name}"
            strip_optimizer(str(p), str(q))
            if total + q.stat().st_size > 15 * 2**20:
                break
            total += q.stat().st_size
            kept.append(q)
        if kept:
            with tarfile.open(Path(out) / f"f{v}.tar", "w") as t:
                for q in kept:
                    t.add(q, arcname=q.name)
    summary["variants"][f"f{v}"] = {
        "freeze": int(v.lstrip("w")),
        "start": "f2 (.device/f2.pt)" if v.startswith("w") else "COCO backbone and neck (.device/backbone.pt)",
        "epochs_done": len(rows),
        "kept": [q.name for q in reversed(kept)],
        "render_val_map50": [float(r.get("metrics/mAP50(B)", "nan")) for r in rows],
        "seconds": [float(r.get("time", "nan")) for r in rows],
    }
json.dump(summary, open(Path(out) / "summary.json", "w"), indent=2)
print(json.dumps(summary, indent=2))
PY
log "done in $(( $(date +%s) - start )) s"
