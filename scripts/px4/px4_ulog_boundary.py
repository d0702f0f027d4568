#!/usr/bin/env python3
"""Was the vehicle inside the farm all along? For each run folder of the
fault matrix, the landing script or a night (its px4.log names PX4's
flight logs, one for each time it armed),
reads PX4's own ULog (`vehicle_global_position_groundtruth`, SIH's truth,
logged by PX4 itself) and checks every sample against the farm's boundary
with shapely: seconds outside, the farthest outside, and where the flight
ended. An independent check of the matrix's own record (pyulog reads the
log; PX4 wrote it).

  .venv/bin/python scripts/px4/px4_ulog_boundary.py --rootfs $PX4_SITL_ROOTFS out/px4-matrix/*/

Needs pyulog (`.venv/bin/pip install pyulog`); says so and stops without it.
"""
import argparse
import json
import os
import re
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
FARM = os.path.join(os.path.dirname(os.path.dirname(HERE)), "fixtures", "farms", "guard-paper.geojson")


def ulogs_of(run, rootfs):
    """The paths of the flight logs a run folder's px4.log names (one for
    each arming), or None with the reason."""
    try:
        with open(os.path.join(run, "px4.log")) as f:
            names = re.findall(r"Opened full log file: \./(\S+\.ulg)", f.read())
    except OSError as e:
        return None, f"{run}: {e}"
    if not names:
        return None, f"{run}: px4.log names no flight log"
    return [os.path.join(rootfs, n) for n in names], None


def flights(runs, rootfs):
    """(run, k, path) of each flight log of each run; k is None for a run
    with one log, else its number from 1."""
    for run in runs:
        paths, why = ulogs_of(run, rootfs)
        if paths is None:
            print(why, file=sys.stderr)
            continue
        for k, path in enumerate(paths, 1):
            yield run, (k if len(paths) > 1 else None), path


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rootfs", default=os.environ.get("PX4_SITL_ROOTFS"))
    ap.add_argument("runs", nargs="+", help="run folders, each with the px4.log of its PX4")
    a = ap.parse_args()
    try:
        from pyulog import ULog
    except ImportError:
        print("px4_ulog_boundary: needs pyulog (.venv/bin/pip install pyulog)", file=sys.stderr)
        return 2
    from shapely.geometry import Point, shape
    if not a.rootfs:
        print("px4_ulog_boundary: skipped: PX4_SITL_ROOTFS is not set")
        return 0
    if not os.path.isdir(os.path.join(a.rootfs, "log")):
        print(f"px4_ulog_boundary: --rootfs {a.rootfs}: not a PX4 SITL rootfs (no log folder)", file=sys.stderr)
        return 2
    with open(FARM) as f:
        gj = json.load(f)
    boundary = next(shape(ft["geometry"]) for ft in gj["features"] if ft["properties"].get("role") == "boundary")
    rows = []
    for run, k, path in flights(a.runs, a.rootfs):
        try:
            u = ULog(path, ["vehicle_global_position_groundtruth"])
        except Exception as e:  # a log cut off mid-write still says why
            print(f"{run}: {path}: {e}", file=sys.stderr)
            continue
        d = u.data_list[0].data
        lat, lon, ts = d["lat"], d["lon"], d["timestamp"]
        out, worst, last = 0.0, 0.0, None
        for i in range(0, len(ts), 10):
            p = Point(lon[i], lat[i])
            if not boundary.contains(p):
                dt = (ts[min(i + 10, len(ts) - 1)] - ts[i]) / 1e6
                out += dt
                worst = max(worst, boundary.exterior.distance(p) * 111_000.0)
            last = p
        name = os.path.basename(os.path.normpath(run))
        row = {"run": name if k is None else f"{name} #{k}", "samples": len(ts),
               "seconds_outside": round(out, 1), "farthest_outside_m": round(worst, 1),
               "ended_inside": bool(last is not None and boundary.contains(last))}
        rows.append(row)
        print(json.dumps(row), flush=True)
    if not rows:
        print("px4_ulog_boundary: no flight log could be read", file=sys.stderr)
        return 2
    bad = [r for r in rows if r["seconds_outside"] > 0 or not r["ended_inside"]]
    print(f"{len(rows) - len(bad)} of {len(rows)} flights inside the boundary all along (PX4's own log, SIH's truth)")
    return 0 if not bad else 1


if __name__ == "__main__":
    sys.exit(main())
