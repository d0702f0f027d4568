#!/usr/bin/env bash
# Makes .venv-train: Ultralytics (with torch, about 3 GB from PyPI), onnx and
# onnxruntime==1.31.1, for training the detector (scripts/train/train_detector.py)
# and for the Ultralytics side of `cargo bench --bench detector`. The test
# command never needs it. Safe to run again.
set -euo pipefail
cd "$(dirname "$0")/../.."
if [ ! -x .venv-train/bin/python ]; then
  python3 -m venv .venv-train
fi
if ! .venv-train/bin/python -c "import ultralytics, onnx, onnxruntime" 2>/dev/null; then
  .venv-train/bin/pip install --quiet --disable-pip-version-check ultralytics onnx onnxslim "onnxruntime==1.31.1"
fi
