#!/usr/bin/env python3
"""Reads back the landing servo's steps from `guard fly --landing-trace`
logs (scripts/px4/px4_landing.py passes it with --sim-camera and keeps each
run's log as runK/guard.log): for each run, how many steps the servo took,
how much its velocity command changed from one step to the next (RMS, and
the jumps over --jump m/s, with what the corrections did at each), and the
steps around the touchdown.

  .venv/bin/python scripts/px4/landing_trace.py out/px4-landing/run*/
  .venv/bin/python scripts/px4/landing_trace.py --around 2.0 out/px4-landing/run3

A trace line: `landing trace t T STAGE fix_age A from_tag X Y Z drift DX DY
correction CX CY command VX VY VZ` (farm axes, m and m/s; see
adapters/src/px4/vehicle/precision.rs), or `... fix_age A no command`.
"""
import argparse
import json
import math
import os
import sys


def steps(log):
    """The servo's steps with a command, from one guard.log."""
    out = []
    with open(log) as f:
        for line in f:
            if "landing trace " not in line:
                continue
            w = line.split("landing trace ", 1)[1].split()
            if "no" in w:
                continue
            try:
                out.append({
                    "t": float(w[1]), "stage": w[2], "fix_age": w[4],
                    "from_tag": [float(x) for x in w[6:9]],
                    "drift": [float(x) for x in w[10:12]],
                    "correction": [float(x) for x in w[13:15]],
                    "command": [float(x) for x in w[16:19]],
                })
            except (IndexError, ValueError) as e:
                raise SystemExit(f"{log}: a trace line it cannot read ({e}): {line.strip()}")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", help="run folders, each with a guard.log")
    ap.add_argument("--jump", type=float, default=0.6, help="a command change this large (m/s) is listed")
    ap.add_argument("--around", type=float, default=0.0, help="print the steps this many seconds before the touchdown")
    a = ap.parse_args()
    for run in a.runs:
        log = os.path.join(run, "guard.log")
        if not os.path.isfile(log):
            print(f"{run}: no guard.log", file=sys.stderr)
            continue
        s = steps(log)
        if len(s) < 2:
            print(json.dumps({"run": run, "steps": len(s), "note": "no trace (run without --landing-trace?)"}))
            continue
        change = [math.hypot(b["command"][0] - p["command"][0], b["command"][1] - p["command"][1])
                  for p, b in zip(s, s[1:])]
        jumps = [{"t": b["t"], "height_m": b["from_tag"][2], "command": [p["command"][:2], b["command"][:2]],
                  "correction": [p["correction"], b["correction"]], "drift": [p["drift"], b["drift"]]}
                 for p, b, d in zip(s, s[1:], change) if d > a.jump]
        down = next((x["t"] for x in s if x["stage"] == "touchdown"), None)
        print(json.dumps({
            "run": run,
            "steps": len(s),
            "command_change_rms_mps": round(math.sqrt(sum(d * d for d in change) / len(change)), 3),
            "jumps": jumps,
            "touchdown_t": down,
        }))
        if a.around and down is not None:
            for x in s:
                if down - a.around <= x["t"] <= down + 1.0:
                    print("  ", json.dumps(x))
    return 0


if __name__ == "__main__":
    sys.exit(main())
