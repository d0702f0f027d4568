#!/usr/bin/env bash
# Renders the evaluation sets (none of them used in training), scores the
# model on each with `guard eval`, writes its model card, and calibrates the
# twin's sensing table. The sets: the training render's own validation split
# (threshold choice), Creek Bend seed 2 in every light and Creek Bend seed 4
# at night (held out: another farm, seed and light mix), and the paper's
# farm seed 3 (calibration).
#   scripts/evaluate_model.sh fixtures/models/deer-yolov8n
set -euo pipefail
cd "$(dirname "$0")/.."
model=${1:-fixtures/models/deer-yolov8n}
g=./target/release/guard
cargo build --release --quiet
render() { [ -f "out/datasets/$1/data.yaml" ] || $g render dataset --farm "fixtures/farms/$2.geojson" --n "$3" --seed "$4" --light "$5" --out "out/datasets/$1" >/dev/null; }
render train-paper-s1 guard-paper 1200 1 day,dusk,night
render heldout-creek-s2 creek-bend 300 2 day,dusk,night
render heldout-creek-s4-night creek-bend 150 4 night
render calib-paper-s3 guard-paper 400 3 day,dusk,night
# The card is rebuilt: its threshold comes from the validation run, and the
# held-out runs then use it (a stale card's threshold must not).
rm -f "$model.json"
$g eval --model "$model.onnx" --data out/datasets/train-paper-s1 --split val --out out/eval/val
python3 scripts/model_card.py "$model" --val out/eval/val/eval.json
$g eval --model "$model.onnx" --data out/datasets/heldout-creek-s2 --out out/eval/heldout-creek-s2
$g eval --model "$model.onnx" --data out/datasets/heldout-creek-s4-night --out out/eval/heldout-creek-s4-night
python3 scripts/model_card.py "$model" --val out/eval/val/eval.json \
  --test out/eval/heldout-creek-s2/eval.json --test out/eval/heldout-creek-s4-night/eval.json
$g eval --model "$model.onnx" --data out/datasets/calib-paper-s3 --out out/eval/calib --calibrate \
  --sensing "fixtures/sensing/detection-$(basename "$model").toml"
