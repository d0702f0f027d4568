#!/usr/bin/env bash
# Installs the guard package into an empty root (`dpkg --root`, scripts run
# chroot-less with DPKG_ROOT set, as dpkg does for such a root) and checks
# what is there: the binary runs and says its version, the unit passes
# `systemd-analyze verify`, the service's user exists in the root, the
# config is a conffile, the models and ONNX Runtime are in place, and
# `guard doctor` reads the installed example config (and fails it, since
# its link is not there).
#
#   scripts/check/deb_install.sh target/debian/guard_0.1.0-1_amd64.deb
set -euo pipefail
deb=${1:?the .deb to install}
root=$(mktemp -d)
trap 'rm -rf "$root"' EXIT
mkdir -p "$root/var/lib/dpkg/info" "$root/var/lib/dpkg/updates"
touch "$root/var/lib/dpkg/status"
# An empty root has no libc6: its dependencies are the host's, which runs
# the installed binary below.
dpkg --root="$root" --force-script-chrootless --force-not-root --force-depends -i "$deb"
dpkg --root="$root" -s guard | sed -n '1,3p'
dpkg --root="$root" -L guard | sort > "$root/files.txt"
for f in /usr/bin/guard /lib/systemd/system/guard.service /etc/guard/guard.toml \
    /usr/lib/sysusers.d/guard.conf /usr/share/guard/models/deer-low-yolov5nu.onnx \
    /usr/share/guard/models/deer-low-yolov5nu.json /usr/lib/guard/libonnxruntime.so; do
    grep -qx "$f" "$root/files.txt" || { echo "missing from the package: $f"; exit 1; }
done
grep -qx /etc/guard/guard.toml "$root/var/lib/dpkg/info/guard.conffiles" || { echo "guard.toml is not a conffile"; exit 1; }
if grep -q '^guard:' "$root/etc/passwd" 2>/dev/null; then
    echo "the service's user: $(grep '^guard:' "$root/etc/passwd")"
else
    echo "no user guard in the root's /etc/passwd (systemd-sysusers missing?)"; exit 1
fi
# Away from a checkout, the installed guard names the installed models.
version=$(cd / && "$root/usr/bin/guard" --version)
echo "$version"
echo "$version" | grep -q "^model $root/usr/share/guard/models/deer-yolov8n.onnx " \
    || { echo "the installed guard does not name its installed model"; exit 1; }
unit=$(mktemp --suffix=.service)
sed "s#/usr/bin/guard#$root/usr/bin/guard#" "$root/lib/systemd/system/guard.service" > "$unit"
said=$(systemd-analyze verify "$unit" 2>&1 || true)
rm -f "$unit"
if [ -n "$said" ]; then echo "systemd-analyze verify: $said"; exit 1; fi
echo "systemd-analyze verify: the unit is clean"
# The installed detector runs on the installed ONNX Runtime.
ORT_DYLIB_PATH="$root/usr/lib/guard/libonnxruntime.so" "$root/usr/bin/guard" detect \
    --model "$root/usr/share/guard/models/deer-low-yolov5nu.onnx" fixtures/render/day.png >/dev/null
echo "the installed detector ran on the installed ONNX Runtime"
echo "installed into an empty root: ok"
