#!/usr/bin/env python3
"""How did each landing end, by PX4's own flight log? For each run folder of
scripts/px4/px4_landing.py (its px4.log names PX4's ULog), reads SIH's truth
(`vehicle_local_position_groundtruth`) and EKF2's estimate
(`vehicle_local_position`) with pyulog, and reports:

- where the vehicle came to rest, from the pad's centre (S1 of the paper
  farm), by the truth: an independent check of the landing script's own
  figure, which it takes from HIL_STATE_QUATERNION;
- how far EKF2's velocity disagreed with the rate of its own position and
  with the truth over the last minute of flight (why GUARD's landing servo
  corrects for it: see core/src/landing/servo.rs).

  .venv/bin/python scripts/px4/px4_ulog_landing.py --rootfs $PX4_SITL_ROOTFS out/px4-landing/run*/

Needs pyulog (`.venv/bin/pip install pyulog`); says so and stops without it.
"""
import argparse
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from px4_fault_matrix import HOME as PAD  # noqa: E402  (S1, where PX4 SITL's home is put)
from px4_ulog_boundary import ulog_of  # noqa: E402


def topic(ulog, name):
    return next(d.data for d in ulog.data_list if d.name == name)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rootfs", default=os.environ.get("PX4_SITL_ROOTFS"))
    ap.add_argument("runs", nargs="+", help="run folders, each with the px4.log of its PX4")
    a = ap.parse_args()
    try:
        import numpy as np
        from pyulog import ULog
    except ImportError:
        print("px4_ulog_landing: needs pyulog (.venv/bin/pip install pyulog)", file=sys.stderr)
        return 2
    if not a.rootfs:
        print("px4_ulog_landing: skipped: PX4_SITL_ROOTFS is not set")
        return 0
    if not os.path.isdir(os.path.join(a.rootfs, "log")):
        print(f"px4_ulog_landing: --rootfs {a.rootfs}: not a PX4 SITL rootfs (no log folder)", file=sys.stderr)
        return 2
    for run in a.runs:
        path, why = ulog_of(run, a.rootfs)
        if path is None:
            print(why, file=sys.stderr)
            continue
        try:
            u = ULog(path, ["vehicle_local_position_groundtruth", "vehicle_local_position"])
        except Exception as e:  # a log cut off mid-write still says why
            print(f"{run}: {path}: {e}", file=sys.stderr)
            continue
        gt, lp = topic(u, "vehicle_local_position_groundtruth"), topic(u, "vehicle_local_position")
        tg, te = gt["timestamp"].astype(float), lp["timestamp"].astype(float)
        # The pad in the truth's local frame.
        lat0, lon0 = float(gt["ref_lat"][-1]), float(gt["ref_lon"][-1])
        pad_n = (PAD[0] - lat0) * 111_132.0
        pad_e = (PAD[1] - lon0) * 111_320.0 * math.cos(math.radians(PAD[0]))
        rest = math.hypot(float(gt["x"][-1]) - pad_n, float(gt["y"][-1]) - pad_e)
        # The last minute in the air: estimate's velocity, the rate of its
        # position (over half a second) and the truth's velocity.
        air = np.nonzero(gt["z"] < -0.5)[0]
        end = tg[air[-1]] if len(air) else tg[-1]
        t = np.arange(max(te[0] + 1e6, end - 60e6), end, 0.1e6)
        inconsistency, error = [], []
        for k in ("x", "y"):
            v = "v" + k
            rate = (np.interp(t + 0.25e6, te, lp[k]) - np.interp(t - 0.25e6, te, lp[k])) / 0.5
            est_v = np.interp(t, te, lp[v])
            inconsistency.append(est_v - rate)
            error.append(est_v - np.interp(t, tg, gt[v]))
        mag = lambda c: np.hypot(c[0], c[1])  # noqa: E731
        row = {
            "run": run,
            "rest_from_pad_m": round(rest, 3),
            "ekf_velocity_minus_its_position_rate_mps": {
                "rms": round(float(np.sqrt(np.mean(mag(inconsistency) ** 2))), 3),
                "max": round(float(np.max(mag(inconsistency))), 3),
            },
            "ekf_velocity_minus_truth_mps": {
                "rms": round(float(np.sqrt(np.mean(mag(error) ** 2))), 3),
                "max": round(float(np.max(mag(error))), 3),
            },
        }
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
