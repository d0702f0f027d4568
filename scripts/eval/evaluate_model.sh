#!/usr/bin/env bash
# Renders the evaluation sets (scripts/eval/eval_datasets.sh), scores the model
# on each with `guard eval`, writes its model card, and calibrates the
# twin's sensing table. The threshold comes from the training render's own
# validation split; Creek Bend seed 2 in every light and Creek Bend seed 4
# at night are held out (another farm, seed and light mix); the paper's
# farm seed 3 calibrates. A model chosen by scripts/train/choose_input_size.sh
# passes its choice.json as the second argument, and the card quotes it.
#   scripts/eval/evaluate_model.sh fixtures/models/deer-yolov8n [out/eval/input-size/choice.json]
set -euo pipefail
cd "$(dirname "$0")/../.."
model=${1:-fixtures/models/deer-yolov8n}
choice=${2:-}
[ -z "$choice" ] || [ -f "$choice" ] || { echo "$0: $choice: no such file" >&2; exit 2; }
source scripts/eval/eval_datasets.sh
# The card is rebuilt: its threshold comes from the validation run, and the
# held-out runs then use it (a stale card's threshold must not).
rm -f "$model.json"
$g eval --model "$model.onnx" --data out/datasets/train-paper-s1 --split val --out out/eval/val
python3 scripts/eval/model_card.py "$model" --val out/eval/val/eval.json
$g eval --model "$model.onnx" --data out/datasets/heldout-creek-s2 --out out/eval/heldout-creek-s2
$g eval --model "$model.onnx" --data out/datasets/heldout-creek-s4-night --out out/eval/heldout-creek-s4-night
python3 scripts/eval/model_card.py "$model" --val out/eval/val/eval.json \
  --test out/eval/heldout-creek-s2/eval.json --test out/eval/heldout-creek-s4-night/eval.json \
  ${choice:+--input-size "$choice"}
$g eval --model "$model.onnx" --data out/datasets/calib-paper-s3 --out out/eval/calib --calibrate \
  --sensing "fixtures/sensing/detection-$(basename "$model").toml"
