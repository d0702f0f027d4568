#!/usr/bin/env bash
# Builds PX4 SITL (SIH, no Gazebo) outside the project, from public snapshots,
# as docs/px4-sitl.md describes. PX4 is never part of GUARD: nothing
# here is committed. Prints the rootfs to export as PX4_SITL_ROOTFS.
#
#   scripts/px4/px4_sitl_build.sh WORKDIR MIRRORS
#
# MIRRORS holds bare git snapshots named owner+name/repo/.git (or owner+name/repo
# for bare ones): UM-iRaL+PX4-Autopilot-2026, mavlink+mavlink,
# ArduPilot+pymavlink, PX4+PX4-GPSDrivers, mavlink+libevents, PX4+heatshrink.
set -euo pipefail
work=${1:?usage: px4_sitl_build.sh WORKDIR MIRRORS}
mirrors=${2:?usage: px4_sitl_build.sh WORKDIR MIRRORS}
src="$work/PX4-Autopilot"

mirror() { # owner+name -> git dir
    local d="$mirrors/$1/repo"
    [ -d "$d/.git" ] && d="$d/.git"
    [ -d "$d" ] || { echo "px4_sitl_build: no snapshot of $1 under $mirrors" >&2; exit 2; }
    echo "$d"
}
# Snapshots lack files of 4 MiB and more (docs, test logs, one CMSIS table
# that only gyro_fft uses); none is needed here, so check out all the rest.
clone_at() { # owner+name dest commit
    rm -rf "$2"
    git clone -q --no-checkout "$(mirror "$1")" "$2"
    git -C "$2" config core.sparseCheckout true
    { echo '/*'; git -C "$2" ls-tree -r -l "$3" | awk '$4 >= 4194304 {print "!/" $5}'; } \
        >"$(git -C "$2" rev-parse --git-dir)/info/sparse-checkout"
    git -C "$2" checkout -q "$3"
}
sub() { # owner+name path commit
    clone_at "$1" "$src/$2" "$3"
}

if [ ! -d "$src/.git" ]; then
    clone_at UM-iRaL+PX4-Autopilot-2026 "$src" 02e73e3b
    sub mavlink+mavlink src/modules/mavlink/mavlink 51a47ee
    sub ArduPilot+pymavlink src/modules/mavlink/mavlink/pymavlink 5977f44
    sub PX4+PX4-GPSDrivers src/drivers/gps/devices 5ed844c
    sub mavlink+libevents src/lib/events/libevents 9ef591c
    sub PX4+heatshrink src/lib/heatshrink/heatshrink 052e6de
    git -C "$src" tag -f v1.17.0 >/dev/null
    board="$src/boards/px4/sitl/default.px4board"
    sed -i 's/^CONFIG_MODULES_GYRO_FFT=y/CONFIG_MODULES_GYRO_FFT=n/; s/^CONFIG_MODULES_UXRCE_DDS_CLIENT=y/CONFIG_MODULES_UXRCE_DDS_CLIENT=n/' "$board"
    grep -q '^CONFIG_MODULES_GYRO_FFT=n' "$board" || echo 'CONFIG_MODULES_GYRO_FFT=n' >>"$board"
    grep -q '^CONFIG_MODULES_UXRCE_DDS_CLIENT=n' "$board" || echo 'CONFIG_MODULES_UXRCE_DDS_CLIENT=n' >>"$board"
fi

command -v cmake >/dev/null && command -v ninja >/dev/null || apt-get install -y cmake ninja-build
venv="$work/venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q empy==3.3.4 jinja2 pyyaml jsonschema kconfiglib future packaging pyros-genmsg setuptools numpy
fi
cd "$src"
PATH="$venv/bin:$PATH" GIT_SUBMODULES_ARE_EVIL=1 make px4_sitl_default
echo "PX4_SITL_ROOTFS=$src/build/px4_sitl_default/rootfs"
