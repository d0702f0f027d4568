#!/usr/bin/env python3
"""`kill -9` of GUARD mid-tour against the real PX4 autopilot (SITL, SIH),
then a restart, as the service's `Restart=always` would do it: what PX4
did (its offboard-loss failsafe, COM_OF_LOSS_T then COM_OBL_RC_ACT), what
the restarted GUARD found and did (its start-up rules), and where the
drone ended, by the simulator's truth.

For each COM_OBL_RC_ACT asked (--obl 3 5: PX4's return, or a hold), a
clean PX4 SITL flies `guard fly --laps 1` through the fault matrix's relay
with its ground-station recorder (PX4's modes, the truth).
Once the drone is on its tour (--kill-after-m from the pad), GUARD is
killed with SIGKILL; --restart-after-s later (wall) the same command
starts again. Passes when PX4 left OFFBOARD on its own before the new
GUARD started, the new GUARD took OFFBOARD back at most once (never from
PX4's return), and the drone ended disarmed on the ground within 2 m of
the pad.

  .venv/bin/python scripts/px4/px4_restart.py --rootfs $PX4_SITL_ROOTFS --out out/px4-restart

Writes OUT/restart.json. Without PX4_SITL_ROOTFS it says so and stops.
"""
import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import px4_fault_matrix as m  # noqa: E402


def started_events(path):
    out = []
    if os.path.exists(path):
        for line in open(path):
            e = json.loads(line)
            if e.get("event") in ("started", "takeover", "reengaged", "docked", "landed_away", "lap_complete"):
                out.append({k: e[k] for k in ("event", "found", "answer", "cause", "laps") if k in e})
    return out


def one(a, obl):
    out = os.path.join(a.out, f"obl{obl}")
    os.makedirs(out, exist_ok=True)
    px4 = guard = relay = ground = None
    r = {"COM_OBL_RC_ACT": obl}
    try:
        px4 = m.start_px4(a.rootfs, out, a.speed)
        m.px4_param(a.rootfs, "COM_OBL_RC_ACT", obl)
        ground = m.Ground()
        ground.start()
        port = m.free_port()
        relay = m.Relay(port)
        relay.start()

        def cmd(k):
            return [a.guard, "fly", "--link", f"udpin:127.0.0.1:{port}", "--farm", m.FARM, "--no-signing",
                    "--laps", "1", "--window-h", "1", "--time-scale", str(a.speed), "--connect-timeout-s", "60",
                    "--log", os.path.join(out, f"events{k}.jsonl")]

        with open(os.path.join(out, "guard1.log"), "w") as g1:
            guard = subprocess.Popen(cmd(1), stdout=g1, stderr=subprocess.STDOUT, cwd=m.REPO)
            deadline = time.time() + a.timeout_s
            while time.time() < deadline and guard.poll() is None:
                time.sleep(0.2)
                with ground.lock:
                    t = ground.truth
                if t and t[2] - m.HOME[2] > 10:
                    e, n = m.to_local((m.HOME[0], m.HOME[1]), t[0], t[1])
                    if math.hypot(e, n) > a.kill_after_m:
                        break
            if guard.poll() is not None:
                raise RuntimeError(f"guard fly ended before the tour (exit {guard.returncode})")
            os.kill(guard.pid, signal.SIGKILL)
            guard.wait()
        t_kill = ground.now()
        with ground.lock:
            t = ground.truth
        e, n = m.to_local((m.HOME[0], m.HOME[1]), t[0], t[1])
        r["killed_at_m_from_pad"] = round(math.hypot(e, n), 1)
        time.sleep(a.restart_after_s)
        t_restart = ground.now()
        with open(os.path.join(out, "guard2.log"), "w") as g2:
            guard = subprocess.Popen(cmd(2), stdout=g2, stderr=subprocess.STDOUT, cwd=m.REPO)
            # Once docked again the run's question is answered (without a
            # dock controller nothing charges the pack, so no lap follows).
            events2 = os.path.join(out, "events2.jsonl")
            deadline = time.time() + a.timeout_s
            while time.time() < deadline and guard.poll() is None:
                time.sleep(0.5)
                if any(e["event"] in ("docked", "landed_away") for e in started_events(events2)):
                    time.sleep(3)
                    break
            if guard.poll() is None:
                guard.terminate()
                guard.wait()
        m.wait_landed(ground, 60)
        with ground.lock:
            t = ground.truth
            modes = list(ground.modes)
            on_ground = not ground.armed and ground.landed == m.mav.MAV_LANDED_STATE_ON_GROUND
        e, n = m.to_local((m.HOME[0], m.HOME[1]), t[0], t[1])
        after = [(round(w - t_kill, 1), m_, arm) for (w, m_, arm) in modes if w >= t_kill]
        names = {m.OFFBOARD: "OFFBOARD", m.LOITER: "AUTO.LOITER", m.RTL: "AUTO.RTL", m.LAND: "AUTO.LAND",
                 m.POSCTL: "POSCTL"}
        r["px4_modes_after_kill"] = [(w, names.get(c, hex(c)), arm) for (w, c, arm) in after]
        left = next((w for (w, c, arm) in after if c != m.OFFBOARD), None)
        r["px4_left_offboard_s_after_kill"] = left
        r["guard_restarted_s_after_kill"] = round(t_restart - t_kill, 1)
        # OFFBOARD entered (armed) after the restart, by PX4's own heartbeat:
        # GUARD's Engage, at most once and only from PX4's hold.
        entries = [w for (w, c, arm) in after if c == m.OFFBOARD and arm and w >= r["guard_restarted_s_after_kill"]]
        r["offboard_entered_after_restart_s_after_kill"] = entries
        r["guard2_exit"] = guard.returncode  # -15: stopped once docked
        r["guard2_events"] = started_events(os.path.join(out, "events2.jsonl"))
        r["end_from_pad_m"] = round(math.hypot(e, n), 2)
        r["on_ground_disarmed"] = on_ground
        # PX4 acted first: it left OFFBOARD before the new GUARD started;
        # the new GUARD took OFFBOARD back at most once, never from PX4's
        # return.
        px4_first = left is not None and left <= r["guard_restarted_s_after_kill"]
        r["pass"] = bool(px4_first and on_ground and r["end_from_pad_m"] <= 2.0 and len(entries) <= 1
                         and (obl != 3 or not entries))
    except Exception as ex:
        r["error"] = str(ex)
        r["pass"] = False
    finally:
        m.shut_down(ground, relay, guard, px4)
    print(json.dumps(r), flush=True)
    return r


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rootfs", default=os.environ.get("PX4_SITL_ROOTFS"))
    ap.add_argument("--guard", default=os.path.join(m.REPO, "target", "release", "guard"))
    ap.add_argument("--out", default=os.path.join(m.REPO, "out", "px4-restart"))
    ap.add_argument("--obl", type=int, nargs="+", default=[3, 5])
    ap.add_argument("--speed", type=float, default=2.0)
    ap.add_argument("--kill-after-m", type=float, default=40.0)
    ap.add_argument("--restart-after-s", type=float, default=5.0)
    ap.add_argument("--timeout-s", type=float, default=600.0)
    a = ap.parse_args()
    if not a.rootfs:
        print("skipped: PX4_SITL_ROOTFS is not set (scripts/px4/px4_sitl_build.sh builds PX4 SITL)")
        return 0
    if not os.path.exists(a.guard):
        print(f"no guard binary at {a.guard}: cargo build --release first", file=sys.stderr)
        return 2
    os.makedirs(a.out, exist_ok=True)
    results = [one(a, obl) for obl in a.obl]
    with open(os.path.join(a.out, "restart.json"), "w") as f:
        json.dump(results, f, indent=1)
    return 0 if all(r["pass"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
