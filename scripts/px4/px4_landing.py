#!/usr/bin/env python3
"""GUARD's landings on the pad against the real PX4 autopilot (SITL, SIH),
judged by the simulator's ground truth: how far from the pad's centre the
drone touched down, how many NAV_LAND commands GUARD sent for it, and how
long the landing took from arrival over the pad.

Each run starts a clean PX4 SITL with its home on the paper farm's station
S1 and flies `guard fly --laps 1` through the fault matrix's relay (which
counts GUARD's commands) with the matrix's ground-station recorder
(HIL_STATE_QUATERNION). By default these are GPS-only landings (PX4's
NAV_LAND over the pad): the baseline a tag-guided landing must beat. With
--sim-camera LIGHT, GUARD lands on the dock's tag: `guard fly --sim-camera`
renders its downward camera from the simulator's truth, and the core's
landing controller steers PX4 with offboard setpoints down to touchdown.
--short-tour flies two waypoints near the pad instead of the whole lap.

--px4-param NAME=VALUE sets a PX4 parameter before each flight, e.g.
EKF2 told SIH's IMU noise (EKF2's defaults, 0.35 and 0.015, are 3 and 6
times under what SIH simulates when armed; told, EKF2's velocity error
fell from 0.3-0.4 to 0.15 m/s RMS): --px4-param EKF2_ACC_NOISE=1.0
--px4-param EKF2_GYR_NOISE=0.1. Each run's landings.json entry names them.

  .venv/bin/python scripts/px4/px4_landing.py --rootfs $PX4_SITL_ROOTFS --runs 3
  .venv/bin/python scripts/px4/px4_landing.py --rootfs $PX4_SITL_ROOTFS --runs 10 --short-tour --sim-camera night

Writes OUT/landings.json, and each run's truth (wall time, east, north,
altitude) to OUT/runK/truth.json. PX4 is never part of GUARD; build it with
scripts/px4/px4_sitl_build.sh. Without PX4_SITL_ROOTFS it says so and stops.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import px4_fault_matrix as m  # noqa: E402


class CountingRelay(m.Relay):
    """The matrix's relay, also noting GUARD's NAV_LAND commands (first
    sends, not retries)."""

    def __init__(self, guard_port):
        super().__init__(guard_port)
        self.land_commands = []

    def intercept(self, data):
        try:
            msgs = self.parser.parse_buffer(data) or []
        except Exception:
            msgs = []
        for x in msgs:
            if x.get_type() == "COMMAND_LONG" and x.command == m.mav.MAV_CMD_NAV_LAND and x.confirmation == 0:
                self.land_commands.append(time.time())
        return super().intercept(data)


def one(a, k):
    out = os.path.join(a.out, f"run{k}")
    os.makedirs(out, exist_ok=True)
    px4 = guard = relay = ground = None
    r = {"run": k, "px4_params": dict(a.px4_param)}
    try:
        px4 = m.start_px4(a.rootfs, out, a.speed)
        for name, value in a.px4_param:
            m.px4_param(a.rootfs, name, value)
        ground = m.Ground()
        ground.start()
        port = m.free_port()
        relay = CountingRelay(port)
        relay.start()
        cmd = [a.guard, "fly", "--link", f"udpin:127.0.0.1:{port}", "--farm", m.FARM, "--no-signing",
               "--laps", "1", "--window-h", "1", "--time-scale", str(a.speed), "--connect-timeout-s", "60",
               "--log", os.path.join(out, "events.jsonl")]
        if a.plan:
            cmd += ["--plan", a.plan]
        if a.sim_camera:
            # Each servo step in guard.log ("landing trace ..."), to read a
            # landing back from.
            cmd += ["--sim-camera", a.sim_camera, "--landing-trace"]
        if a.scenario:
            cmd += ["--scenario", a.scenario]
        with open(os.path.join(out, "guard.log"), "w") as gerr:
            guard = subprocess.Popen(cmd, stdout=gerr, stderr=subprocess.STDOUT, cwd=m.REPO)
            track = []  # (wall, east, north, alt) of the truth
            airborne = False
            deadline = time.time() + a.timeout_s
            while time.time() < deadline and guard.poll() is None:
                time.sleep(0.2)
                with ground.lock:
                    t, landed = ground.truth, ground.landed
                airborne |= landed == m.mav.MAV_LANDED_STATE_IN_AIR
                if t:
                    e, n = m.to_local((m.HOME[0], m.HOME[1]), t[0], t[1])
                    track.append((time.time(), e, n, t[2]))
            if guard.poll() is None:
                guard.kill()
        # PX4 finishes a landing under way.
        m.wait_landed(ground, 60)
        with ground.lock:
            t = ground.truth
            on_ground = not ground.armed and ground.landed == m.mav.MAV_LANDED_STATE_ON_GROUND
        e, n = m.to_local((m.HOME[0], m.HOME[1]), t[0], t[1]) if t else (float("nan"),) * 2
        with open(os.path.join(out, "truth.json"), "w") as f:
            json.dump({"home": m.HOME, "track": track}, f)
        r["flew"] = airborne
        r["guard_exit"] = guard.returncode
        r["on_ground_disarmed"] = on_ground
        r["touchdown_from_pad_m"] = round(math.hypot(e, n), 3)
        r["nav_land_commands"] = len(relay.land_commands)
        # Arrival over the pad: the last time the truth came within 1.5 m of
        # the pad while still above 5 m, before the first NAV_LAND (GPS-only
        # landings) or before touchdown (tag landings touch down under
        # offboard control); touchdown: the truth first below 0.2 m after.
        first_land = relay.land_commands[0] if relay.land_commands else None
        arrive = None
        for w, x, y, z in track:
            if (first_land and w > first_land) or (arrive and z - m.HOME[2] < 0.2):
                break
            if math.hypot(x, y) < 1.5 and z - m.HOME[2] > 5:
                arrive = arrive or w
            elif arrive and math.hypot(x, y) >= 1.5:
                arrive = None
        # Touchdown: from when the truth stays below 0.2 m to the end (an
        # attempt that went that low and climbed again does not count).
        down = None
        for w, x, y, z in track:
            if arrive and w > arrive and z - m.HOME[2] < 0.2:
                down = down or w
            else:
                down = None
        if arrive and down:
            r["landing_s_from_arrival"] = round((down - arrive) * a.speed, 1)
        r["pass"] = bool(airborne and on_ground and r["nav_land_commands"] == 1)
        if a.sim_camera:
            # A tag-guided landing touches down under offboard control (a
            # NAV_LAND only when PX4 has not landed it in time): within
            # 10 cm, in 30 s.
            r["pass"] = bool(airborne and on_ground and r["nav_land_commands"] <= 1
                             and r["touchdown_from_pad_m"] <= 0.10
                             and r.get("landing_s_from_arrival", 1e9) <= 30.0)
    except Exception as ex:
        r["error"] = str(ex)
        r["pass"] = False
    finally:
        m.shut_down(ground, relay, guard, px4)
    print(json.dumps(r), flush=True)
    return r


def px4_param_arg(s):
    name, eq, value = s.partition("=")
    if not eq or not name or not value:
        raise argparse.ArgumentTypeError(f"--px4-param {s!r}: expected NAME=VALUE, e.g. EKF2_GYR_NOISE=0.1")
    try:
        float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--px4-param {s!r}: the value {value!r} is not a number")
    return name, value


def short_plan(a):
    """The farm's plan with drone 1's tour cut to its first two waypoints."""
    path = os.path.join(a.out, "short-plan.json")
    subprocess.run([a.guard, "plan", m.FARM, "--out", path], check=True, capture_output=True)
    with open(path) as f:
        plan = json.load(f)
    plan["drones"][0]["waypoint_order"] = plan["drones"][0]["waypoint_order"][:2]
    with open(path, "w") as f:
        json.dump(plan, f)
    return path


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rootfs", default=os.environ.get("PX4_SITL_ROOTFS"))
    ap.add_argument("--guard", default=os.path.join(m.REPO, "target", "release", "guard"))
    ap.add_argument("--out", default=os.path.join(m.REPO, "out", "px4-landing"))
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--timeout-s", type=float, default=600.0)
    ap.add_argument("--sim-camera", default=None, metavar="LIGHT",
                    help="land on the dock's tag with guard fly's simulated camera in this light")
    ap.add_argument("--short-tour", action="store_true", help="fly two waypoints near the pad, not the lap")
    ap.add_argument("--scenario", default=None, help="a scenario TOML for guard fly (its [landing.controller])")
    ap.add_argument("--px4-param", action="append", default=[], type=px4_param_arg, metavar="NAME=VALUE",
                    help="a PX4 parameter set before the flight (repeatable): e.g. EKF2_GYR_NOISE=0.1")
    a = ap.parse_args()
    if not a.rootfs:
        print("skipped: PX4_SITL_ROOTFS is not set (scripts/px4/px4_sitl_build.sh builds PX4 SITL)")
        return 0
    if not os.path.isfile(a.guard):
        print(f"{a.guard}: no such file: cargo build --release first", file=sys.stderr)
        return 2
    os.makedirs(a.out, exist_ok=True)
    a.plan = short_plan(a) if a.short_tour else None
    results = [one(a, k) for k in range(a.runs)]
    with open(os.path.join(a.out, "landings.json"), "w") as f:
        json.dump(results, f, indent=2)
    ok = sum(1 for r in results if r.get("pass"))
    what = "within 10 cm in 30 s" if a.sim_camera else "on the ground with one NAV_LAND"
    print(f"{ok} of {len(results)} landings {what}; written to {a.out}/landings.json")
    return 0 if ok == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
