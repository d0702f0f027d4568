#!/usr/bin/env bash
# Packs what scripts/device/device_train.sh needs on a GPU machine into .device/
# (git-ignored), here, where the package registries can be reached and the
# GPU machine cannot reach anything:
#
#   .device/guard        this checkout's release build (renders the training set there)
#   .device/backbone.pt  the COCO backbone and neck (scripts/train/pretrained_backbone.py)
#   .device/f2.pt        f2, the frozen low model, rebuilt from its ONNX file (docs/real-deer.md), when
#                        out/models/deer-low-f2-rebuilt.pt is there: the start of device_train.sh's
#                        w variants, whose runs device_results.sh mixes with it (WiSE-FT)
#   .device/whl/         the wheels of Ultralytics, ultralytics-thop and -platform, as .venv-train has them
#                        (the machine's image has torch, OpenCV and Pillow; polars stays behind,
#                        train_detector.py trains without it)
#   .device/gl/          the Vulkan loader (Debian packages) for the renderer on the NVIDIA driver
#
# Then, with the device tool: run command `scripts/device/device_train.sh`, carry [".device"],
# timeout_s 600; bring the results back with scripts/device/device_results.sh.
# Checks that the working tree and .device together stay under the 64 MiB a
# call may carry.
set -euo pipefail
cd "$(dirname "$0")/../.."
d=.device
fail() { echo "device_prepare: $*" >&2; exit 2; }
[ -f out/models/yolov5nu-coco-backbone.pt ] \
  || fail "out/models/yolov5nu-coco-backbone.pt is missing: run scripts/train/pretrained_backbone.py (docs/real-deer.md)"
[ -x .venv-train/bin/python ] || fail "run scripts/train/setup_train.sh first"
cargo build --release --quiet
rm -rf "$d"
mkdir -p "$d/whl" "$d/gl"
cp target/release/guard "$d/guard"
cp out/models/yolov5nu-coco-backbone.pt "$d/backbone.pt"
if [ -f out/models/deer-low-f2-rebuilt.pt ]; then
  # In half precision, as Ultralytics stores its own checkpoints: 5 of the 64 MiB a call carries, not 10.
  .venv-train/bin/python -c "import sys, torch; ck = torch.load(sys.argv[1], weights_only=False); ck['model'] = ck['model'].half(); torch.save(ck, sys.argv[2])" \
    out/models/deer-low-f2-rebuilt.pt "$d/f2.pt"
else
  echo "device_prepare: no out/models/deer-low-f2-rebuilt.pt (docs/real-deer.md makes it): the w variants of device_train.sh will be refused" >&2
fi
version() { .venv-train/bin/python -c "import importlib.metadata as m; print(m.version('$1'))"; }
for pkg in ultralytics ultralytics-thop ultralytics-platform; do
  .venv-train/bin/python -m pip download --quiet --no-deps --only-binary=:all: --python-version 3.12 \
    --implementation cp --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 \
    --platform manylinux2014_x86_64 --platform any -d "$d/whl" "$pkg==$(version "$pkg")"
done
o='-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists=/tmp/guard-apt-amd64'
mkdir -p /tmp/guard-apt-amd64/partial
# shellcheck disable=SC2086
apt-get $o update -qq >/dev/null
# shellcheck disable=SC2086
(cd "$d/gl" && apt-get $o download -qq libvulkan1 libegl1 libglvnd0 libopengl0 libgl1 libglx0 libgles2)
tree=$(git ls-files -z --cached --others --exclude-standard | xargs -0 du -cb 2>/dev/null | tail -1 | cut -f1)
dev=$(du -sb "$d" | cut -f1)
total=$(( (tree + dev) / 1048576 ))
echo "device_prepare: .device is $((dev / 1048576)) MiB; with the working tree $total MiB of the 64 a call carries"
[ "$total" -lt 64 ] || fail "over 64 MiB: the call would be refused"
echo 'device_prepare: now run on the GPU machine: scripts/device/device_train.sh (carry [".device"], timeout_s 600)'
