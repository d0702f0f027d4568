#!/usr/bin/env bash
# Builds the drone computer's Debian package with cargo-deb: the release
# binary, the unit, the service's user, an example config, the models and
# their cards, ONNX Runtime (the PyPI wheel's library, as `guard` uses it
# here), the docs. Then installs it into an empty root with `dpkg --root`
# and checks what landed there (scripts/check/deb_install.sh).
#
#   scripts/package/build_deb.sh            # -> target/debian/guard_VERSION_ARCH.deb
set -euo pipefail
cd "$(dirname "$0")/../.."
command -v cargo-deb >/dev/null || cargo install cargo-deb --locked
[ -x .venv/bin/python ] || scripts/setup.sh
lib=$(ls .venv/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.* | head -1)
mkdir -p target/deb-stage
cp "$lib" target/deb-stage/libonnxruntime.so
cargo build --release --bin guard
cargo deb --no-build --no-strip
deb=$(ls -t target/debian/guard_*.deb | head -1)
echo "package: $deb ($(du -h "$deb" | cut -f1))"
scripts/check/deb_install.sh "$deb"
