#!/usr/bin/env bash
# Installs what GUARD's commands and tests need beyond the Rust toolchain:
# Mesa's software Vulkan (lavapipe) for the offscreen renderer where there
# is no GPU, libclang for the V4L2 bindings (generated at build time), and
# a local Python environment (.venv) with shapely, used to check plans,
# pymavlink, for the PX4 test vehicle, OpenCV, to decode the rendered dock
# marker and check camera frames, onnxruntime==1.31.1, whose
# libonnxruntime.so the detector loads, mcap, which reads flight records
# as Foxglove does, and Playwright, which drives
# Debian's Chromium (also installed here) in the ground station's test,
# Gymnasium and PettingZoo, for the environments over the twin, and Ray,
# for season sweeps.
# Safe to run again; does nothing that is already done.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v cargo >/dev/null || { echo "setup: cargo is missing: install Rust (rustup) first" >&2; exit 1; }
# apt_install WHY PACKAGE...: installs Debian packages (as root, or with
# sudo), refreshing the package lists once if the first try fails.
apt_install() {
  local why=$1 as_root=""
  shift
  [ "$(id -u)" -eq 0 ] || as_root="sudo"
  echo "setup: installing $* ($why)" >&2
  $as_root apt-get install -y -qq "$@" >/dev/null 2>&1 \
    || { $as_root apt-get update -qq && $as_root apt-get install -y -qq "$@" >/dev/null; } \
    || { echo "setup: could not install $*; $why needs it" >&2; exit 1; }
}
# A Vulkan driver for wgpu: lavapipe renders on the CPU.
if ! ls /usr/share/vulkan/icd.d/*.json >/dev/null 2>&1 || ! ldconfig -p 2>/dev/null | grep 'libvulkan.so.1' >/dev/null; then
  apt_install "the offscreen renderer" mesa-vulkan-drivers libvulkan1
fi
# libclang: the v4l crate generates its V4L2 bindings with bindgen at build time.
if ! ldconfig -p 2>/dev/null | grep -q 'libclang[-.0-9]*\.so'; then
  apt_install "building the V4L2 camera adapter" libclang-dev
fi
# Chromium, for the ground station's browser test (Debian's; Playwright
# drives it, and never downloads a browser of its own).
if [ ! -x /usr/bin/chromium ]; then
  apt_install "the ground station's browser test" chromium
fi
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
if ! .venv/bin/python -c "import shapely" 2>/dev/null; then
  .venv/bin/pip install --quiet --disable-pip-version-check "shapely>=2,<3"
fi
# pymavlink: an independent MAVLink implementation, for the PX4 test vehicle.
if ! .venv/bin/python -c "import pymavlink" 2>/dev/null; then
  .venv/bin/pip install --quiet --disable-pip-version-check "pymavlink>=2.4,<3"
fi
# OpenCV: an independent ArUco decoder for the rendered dock marker.
if ! .venv/bin/python -c "import cv2" 2>/dev/null; then
  .venv/bin/pip install --quiet --disable-pip-version-check "opencv-python-headless>=4.8,<6"
fi
# ONNX Runtime: the detector loads libonnxruntime.so from this wheel (and
# the tests compare with its Python API).
if ! .venv/bin/python -c "import onnxruntime" 2>/dev/null; then
  .venv/bin/pip install --quiet --disable-pip-version-check "onnxruntime==1.31.1"
fi
# mcap: an independent reader of GUARD's flight records (Foxglove's own).
if ! .venv/bin/python -c "import mcap" 2>/dev/null; then
  .venv/bin/pip install --quiet --disable-pip-version-check "mcap>=1.1,<2"
fi
# Playwright for Python: drives Debian's Chromium in the station's test.
if ! .venv/bin/python -c "import playwright" 2>/dev/null; then
  .venv/bin/pip install --quiet --disable-pip-version-check "playwright>=1.40,<2"
fi
# Gymnasium and PettingZoo, for the environments over the twin, and Ray,
# for season sweeps (guard.env, guard.sweep; the extras of ./python).
if ! .venv/bin/python -c "import gymnasium, pettingzoo" 2>/dev/null; then
  .venv/bin/pip install --quiet --disable-pip-version-check "gymnasium>=1.0,<2" "pettingzoo>=1.24,<2"
fi
if ! .venv/bin/python -c "import ray" 2>/dev/null; then
  .venv/bin/pip install --quiet --disable-pip-version-check "ray>=2.9,<3"
fi
