#!/usr/bin/env bash
# Renders the detector's training set from the paper farm only (Creek Bend
# stays held out): the patrol's drone views, cut into 320 px crops at full
# resolution (scripts/train/crop_dataset.py), and the low views that teach a deer's
# side, front and back: a camera 0.4-2.2 m up (60 and 50 degree lenses) and
# a low drone 2.5-10 m up (75 degrees), with distractors (turkeys, dogs, cattle,
# people, bales, stumps). Writes out/datasets/train-mixed/data.yaml listing
# them all. Needs a release build and .venv-train (scripts/train/setup_train.sh).
#
#   scripts/train/render_training_set.sh [GROUND_N] [OBLIQUE_N] [NEAR_GROUND_N] [DRONE_S1_N] [DRONE_S5_N]
#
# The environment may name another renderer (GUARD_BIN), Python (PYTHON),
# datasets folder (DATASETS) and how many sets render at once (JOBS, 1):
# scripts/device/device_train.sh renders on a GPU machine that way.
set -euo pipefail
cd "$(dirname "$0")/../.."
ground_n=${1:-3000}
oblique_n=${2:-1500}
near_n=${3:-2500}
s1_n=${4:-1200}
s5_n=${5:-600}
g=${GUARD_BIN:-./target/release/guard}
py=${PYTHON:-.venv-train/bin/python}
jobs=${JOBS:-1}
[ -x "$g" ] || { echo "render_training_set: $g: build first: cargo build --release" >&2; exit 1; }
"$py" -c "import PIL" 2>/dev/null || { echo "render_training_set: $py has no Pillow: run scripts/train/setup_train.sh first" >&2; exit 1; }
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then export XDG_RUNTIME_DIR="$(mktemp -d)"; fi
farm=fixtures/farms/guard-paper.geojson
d=${DATASETS:-out/datasets}
mkdir -p "$d"
pids=()
render() { # NAME ARGS...: renders DATASETS/NAME unless it is there (JOBS at once)
  local name=$1; shift
  if [ ! -f "$d/$name/data.yaml" ]; then
    rm -rf "${d:?}/$name"
    "$g" render dataset --farm "$farm" --out "$d/$name" "$@" &
    pids+=($!)
    if [ "${#pids[@]}" -ge "$jobs" ]; then wait_all; fi
  fi
}
wait_all() { # fails if any render failed
  local p
  for p in "${pids[@]}"; do wait "$p" || { echo "render_training_set: a render failed" >&2; exit 1; }; done
  pids=()
}
render train-paper-s1 --n "$s1_n" --seed 1 --light day,dusk,night
render train-paper-s5 --n "$s5_n" --seed 5 --light day,dusk,night
render train-paper-ground-s13 --n "$ground_n" --seed 13 --light day,dusk,night --view ground --hfov-deg 60 --size 512
render train-paper-ground-s15 --n "$near_n" --seed 15 --light day,dusk,night --view ground --hfov-deg 50 --size 512
render train-paper-oblique-s14 --n "$oblique_n" --seed 14 --light day,dusk,night --view oblique --hfov-deg 75 --size 512
wait_all
for s in 1 5; do
  [ -f "$d/train-paper-s$s-crops320/data.yaml" ] \
    || "$py" scripts/train/crop_dataset.py "$d/train-paper-s$s" "$d/train-paper-s$s-crops320"
done
mkdir -p "$d/train-mixed"
root=$(cd "$d" && pwd)
{
  echo "# GUARD training set: drone crops and low views of the paper farm (scripts/train/render_training_set.sh)"
  echo "path: $root"
  echo "train:"
  for n in train-paper-s1-crops320 train-paper-s5-crops320 train-paper-ground-s13 train-paper-ground-s15 train-paper-oblique-s14; do
    echo "  - $n/images/train"
  done
  echo "val:"
  for n in train-paper-s1-crops320 train-paper-s5-crops320 train-paper-ground-s13 train-paper-ground-s15 train-paper-oblique-s14; do
    echo "  - $n/images/val"
  done
  echo "names:"
  echo "  0: deer"
} > "$d/train-mixed/data.yaml"
echo "render_training_set: $d/train-mixed/data.yaml"
