#!/usr/bin/env python3
"""A night of the service (`guard run CONFIG --nights N`) against the real
PX4 autopilot (SITL, SIH) at a speed factor, with a dock emulator and the
rendered downward camera for each tag landing, judged by the simulator's
truth.

PX4 runs GUARD's set-up (COM_OBL_RC_ACT 3, COM_LOW_BAT_ACT 3, EKF2 told
SIH's IMU noise) with SIH's battery draining over --bat-drain-s of flight
(SIH refills it at once when disarmed; the dock's charger below is what
GUARD waits for). The dock emulator speaks `adapters/src/dock.rs`'s line
protocol over TCP: its contacts close when the truth puts the drone
disarmed within --contact-m of the pad, and a charge runs constant current
then constant voltage for --charge-s of simulated time. The service's
config is written with compressed nights ([sim] night_h, day_h at the
speed factor).

Reports (OUT/night.json): sorties, landings and each touchdown's distance
from the pad by the truth, charge cycles, the service's memory (VmRSS)
at the start and the end, the wall time, the speed factor, and whether
each night's record replays to the same commands.

  .venv/bin/python scripts/px4/px4_night.py --rootfs $PX4_SITL_ROOTFS --night-h 1 --speed 3

Without PX4_SITL_ROOTFS it says so and stops.
"""
import argparse
import glob
import json
import math
import os
import socket
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import px4_fault_matrix as m  # noqa: E402


class Dock(threading.Thread):
    """The dock controller's side of the line protocol, on a TCP port."""

    def __init__(self, ground, speed, contact_m, charge_s):
        super().__init__(daemon=True)
        self.ground, self.speed, self.contact_m, self.charge_s = ground, speed, contact_m, charge_s
        self.srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.srv.bind(("127.0.0.1", 0))
        self.srv.listen(1)
        self.srv.settimeout(0.2)
        self.port = self.srv.getsockname()[1]
        self.stop = False
        self.charging_since = None  # wall time
        self.sessions = 0

    def contacts(self):
        with self.ground.lock:
            t, armed, landed = self.ground.truth, self.ground.armed, self.ground.landed
        if not t or armed or landed != m.mav.MAV_LANDED_STATE_ON_GROUND:
            return False
        e, n = m.to_local((m.HOME[0], m.HOME[1]), t[0], t[1])
        return math.hypot(e, n) <= self.contact_m

    def run(self):
        conn, buf = None, b""
        next_status = 0.0
        while not self.stop:
            if conn is None:
                try:
                    conn, _ = self.srv.accept()
                    conn.settimeout(0.05)
                except socket.timeout:
                    continue
            try:
                data = conn.recv(4096)
                if data == b"":
                    conn = None
                    continue
                buf += data
            except socket.timeout:
                pass
            except OSError:
                conn = None
                continue
            closed = self.contacts()
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                line = line.strip()
                if line == b"CHARGE START" and closed and self.charging_since is None:
                    self.charging_since = time.time()
                    self.sessions += 1
                elif line == b"CHARGE STOP":
                    self.charging_since = None
            if not closed:
                self.charging_since = None
            if time.time() >= next_status:
                state, frac = "idle", 0.0
                if self.charging_since is not None:
                    frac = min(1.0, (time.time() - self.charging_since) * self.speed / self.charge_s)
                    state = "complete" if frac >= 1.0 else ("cv" if frac > 0.8 else "cc")
                cells = ",".join(f"{3.5 + 0.7 * frac:.3f}" for _ in range(6))
                mohm = "21.0" if closed else "-"
                ah = 7.5 * frac
                line = (f"STATUS contacts={1 if closed else 0} mohm={mohm} charger={state} cells={cells} "
                        f"temp_c=25.0 fuse=0 ah={ah:.3f}\n")
                try:
                    conn.sendall(line.encode())
                except OSError:
                    conn = None
                next_status = time.time() + 0.5 / self.speed


def rss_kb(pid):
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rootfs", default=os.environ.get("PX4_SITL_ROOTFS"))
    ap.add_argument("--guard", default=os.path.join(m.REPO, "target", "release", "guard"))
    ap.add_argument("--out", default=os.path.join(m.REPO, "out", "px4-night"))
    ap.add_argument("--speed", type=float, default=3.0)
    ap.add_argument("--night-h", type=float, default=1.0)
    ap.add_argument("--day-h", type=float, default=0.1)
    ap.add_argument("--nights", type=int, default=1)
    ap.add_argument("--sim-camera", default="night")
    ap.add_argument("--bat-drain-s", type=float, default=900.0)
    ap.add_argument("--contact-m", type=float, default=0.25)
    ap.add_argument("--charge-s", type=float, default=300.0)
    a = ap.parse_args()
    if not a.rootfs:
        print("skipped: PX4_SITL_ROOTFS is not set (scripts/px4/px4_sitl_build.sh builds PX4 SITL)")
        return 0
    os.makedirs(a.out, exist_ok=True)
    for f in glob.glob(os.path.join(a.out, "records", "*")):
        os.remove(f)
    px4 = guard = relay = ground = dock = None
    r = {"speed": a.speed, "night_h": a.night_h, "nights": a.nights, "sim_camera": a.sim_camera}
    try:
        px4 = m.start_px4(a.rootfs, a.out, a.speed)
        for k, v in [("COM_OBL_RC_ACT", 3), ("COM_LOW_BAT_ACT", 3), ("EKF2_ACC_NOISE", 1.0),
                     ("EKF2_GYR_NOISE", 0.1), ("SIM_BAT_DRAIN", a.bat_drain_s), ("SIM_BAT_MIN_PCT", 5)]:
            m.px4_param(a.rootfs, k, v)
        ground = m.Ground()
        ground.start()
        port = m.free_port()
        relay = m.Relay(port)
        relay.start()
        dock = Dock(ground, a.speed, a.contact_m, a.charge_s)
        dock.start()
        cfg = os.path.join(a.out, "guard.toml")
        with open(cfg, "w") as f:
            f.write(f"""[farm]
map = "{m.FARM}"

[link]
url = "udpin:127.0.0.1:{port}"
signing = false
connect_timeout_s = 60.0

[dock]
url = "tcp:127.0.0.1:{dock.port}"

[camera]
sim_light = "{a.sim_camera}"

[records]
dir = "records"

[schedule]
lead_min = 0.0

[sim]
time_scale = {a.speed}
night_h = {a.night_h}
day_h = {a.day_h}
""")
        t0 = time.time()
        rss = []
        touchdowns = []
        was_armed = False
        with open(os.path.join(a.out, "guard.log"), "w") as log:
            guard = subprocess.Popen([a.guard, "run", cfg, "--nights", str(a.nights)], stdout=log,
                                     stderr=subprocess.STDOUT, cwd=m.REPO)
            limit = (a.night_h + a.day_h) * a.nights * 3600 / a.speed + 600
            next_rss = time.time() + 10
            while guard.poll() is None and time.time() - t0 < limit:
                time.sleep(0.2)
                with ground.lock:
                    armed, t = ground.armed, ground.truth
                if was_armed and not armed and t:
                    e, n = m.to_local((m.HOME[0], m.HOME[1]), t[0], t[1])
                    touchdowns.append(round(math.hypot(e, n), 3))
                was_armed = armed
                if time.time() >= next_rss:
                    rss.append((round(time.time() - t0), rss_kb(guard.pid)))
                    next_rss = time.time() + 30
            if guard.poll() is None:
                guard.kill()
        r["wall_s"] = round(time.time() - t0)
        r["guard_exit"] = guard.returncode
        r["rss_kb_first_last"] = [rss[0], rss[-1]] if rss else None
        r["rss_kb_max"] = max((k for _, k in rss if k), default=None)
        r["rss_kb_every_30_s"] = rss
        r["touchdowns_from_pad_m"] = touchdowns
        r["within_10_cm"] = sum(1 for d in touchdowns if d <= 0.10)
        r["dock_charge_sessions"] = dock.sessions
        nights = []
        for log_path in sorted(glob.glob(os.path.join(a.out, "records", "*.jsonl"))):
            ev = [json.loads(x) for x in open(log_path)]
            n = lambda name: sum(1 for e in ev if e.get("event") == name)  # noqa: E731
            rec = log_path[:-len(".jsonl")] + ".mcap"
            rep = subprocess.run([a.guard, "replay", rec], capture_output=True, text=True, cwd=m.REPO)
            nights.append({"log": os.path.basename(log_path), "took_off": n("took_off"), "landed": n("landed"),
                           "docked": n("docked"), "charge_complete": n("charge_complete"),
                           "laps": n("lap_complete"), "takeovers": n("takeover"),
                           "landed_away": n("landed_away"), "docking_abandoned": n("docking_abandoned"),
                           "replay_same": "calls replayed: the same" in rep.stdout})
        r["nights"] = nights
        r["pass"] = bool(nights and all(x["replay_same"] and x["landed_away"] == 0 for x in nights)
                         and guard.returncode == 0)
    except Exception as ex:
        r["error"] = str(ex)
        r["pass"] = False
    finally:
        if dock:
            dock.stop = True
        m.shut_down(ground, relay, guard, px4)
    print(json.dumps(r, indent=1), flush=True)
    with open(os.path.join(a.out, "night.json"), "w") as f:
        json.dump(r, f, indent=1)
    return 0 if r["pass"] else 1


if __name__ == "__main__":
    sys.exit(main())
