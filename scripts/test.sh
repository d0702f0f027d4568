#!/usr/bin/env bash
# GUARD's whole test suite: every Rust test (unit, property, end-to-end),
# then an independent shapely check of plans made by the `guard` command.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
# Every crate built against RustSec's advisories (the snapshot in
# audit/advisory-db; nothing fetched).
scripts/check/advisories.sh
# The property tests draw the same cases on every run, so that a submission
# passes or fails on its own code; new cases are drawn by hand with
# scripts/explore_props.sh, and what it finds goes to the regressions files.
export PROPTEST_RNG_SEED="${PROPTEST_RNG_SEED:-20261217}"
# Mesa's Vulkan (lavapipe) asks for a runtime folder; give it a private one.
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
  export XDG_RUNTIME_DIR="$(mktemp -d)"
fi
# The Python bindings, built from this checkout (maturin, through pip),
# so that their test runs the twin of this very commit.
.venv/bin/pip install --quiet --disable-pip-version-check --force-reinstall --no-deps ./python
GUARD_REQUIRE_PYMAVLINK=1 GUARD_REQUIRE_RENDER=1 GUARD_REQUIRE_ONNX=1 GUARD_REQUIRE_BROWSER=1 GUARD_REQUIRE_BINDINGS=1 cargo test --workspace --release --features guard/v4l2
# The tests above leave a V4L2 build at target/release/guard; put the
# default build back (what `cargo build --release` makes, and what the
# README's commands run), and check that it is the one in place.
cargo build --release --quiet
if ! ./target/release/guard --version | grep -qx "features none"; then
  echo "target/release/guard is not the default build:" >&2
  ./target/release/guard --version >&2
  exit 1
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
fails=0
checks=0
for farm in fixtures/farms/guard-paper.geojson fixtures/farms/creek-bend.geojson; do
  for args in "--drones 1" "--drones 2 --split optimized" "--drones 1 --solver back-and-forth" "--drones 2 --solver as --ants 60 --iterations 20"; do
    name=$(basename "$farm" .geojson)-$(echo "$args" | tr ' ' '_')
    ./target/release/guard plan "$farm" $args --out "$out/$name.json" 2>/dev/null
    checks=$((checks + 1))
    if ! .venv/bin/python scripts/check/check_plan.py "$farm" "$out/$name.json"; then
      fails=$((fails + 1))
    fi
  done
done
echo "shapely plan checks: $((checks - fails)) passed, $fails failed"
[ "$fails" -eq 0 ]
