#!/usr/bin/env python3
"""A night of the service (`guard run CONFIG --nights N`) against the real
PX4 autopilot (SITL, SIH) at a speed factor, with a dock emulator and the
rendered downward camera for each tag landing, judged by the simulator's
truth.

PX4 runs GUARD's set-up (COM_OBL_RC_ACT 3, COM_LOW_BAT_ACT 3, EKF2 told
SIH's IMU noise). SIH's own battery is stopped, since it refills itself
the moment the drone disarms; the pack here (`Pack`) is one that nothing
refills but the dock: it drains by --flight-a while armed, and PX4 reads
it as an external battery (BATTERY_STATUS from the same system, sent on
its ground-station link), so PX4's low-battery failsafes, GUARD and the
dock all see the same charge. The dock emulator speaks
`adapters/src/dock.rs`'s line protocol over TCP: its contacts close when
the truth puts the drone disarmed within --contact-m of the pad, and its
charger is the twin's (`twin/src/charger.rs`): 6 A constant current, then
4.2 V a cell until the current falls under 0.75 A, in simulated time. The
service's config is written with compressed nights ([sim] night_h, day_h
at the speed factor).

Reports (OUT/night.json): sorties, landings and each touchdown's distance
from the pad by the truth, charge cycles and the pack's charge at each
take-off and touchdown, the service's memory (VmRSS)
at the start and the end, the wall time, the speed factor, and whether
each night's record replays to the same commands.

With --deer-seed the night is a hardware-in-the-loop twin: the twin's
deer come in, graze and flee from the vehicle where SIH truly flies it,
and the patrol camera sees them through the scenario's sensing table
(--scenario) from SIH's truth (with --deer-render, frames with a deer in
view are rendered and run through the detector); the report adds the deer
confirmed, the deterrence flights, and the herds scared off.

With --drones 2 there are two PX4 instances (PX4's `-i 1` on its own
ports, MAVLink system 2, home on the second dock), each with its own
pack, dock, service and part of the plan, and the report adds the
smallest separation between the two by the truth.

  .venv/bin/python scripts/px4/px4_night.py --rootfs $PX4_SITL_ROOTFS --night-h 1 --speed 2

Without PX4_SITL_ROOTFS it says so and stops.
"""
import argparse
import glob
import json
import math
import os
import shutil
import socket
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import px4_fault_matrix as m  # noqa: E402
from px4_sim import dock_status_line  # noqa: E402


# The twin's LiPo open-circuit voltage by state of charge (twin/src/battery.rs).
OCV = [(0.0, 3.27), (0.05, 3.61), (0.1, 3.69), (0.2, 3.73), (0.3, 3.77), (0.4, 3.79), (0.5, 3.82),
       (0.6, 3.87), (0.7, 3.92), (0.8, 3.98), (0.9, 4.06), (1.0, 4.20)]


def ocv(soc):
    s = min(1.0, max(0.0, soc))
    for (s0, v0), (s1, v1) in zip(OCV, OCV[1:]):
        if s <= s1:
            return v0 + (v1 - v0) * (s - s0) / (s1 - s0)
    return OCV[-1][1]


class Pack:
    """The flight pack, 6S 7.5 Ah as the twin's, that only the dock
    refills. Its charger follows the twin's (`twin/src/charger.rs`): 6 A
    until a cell's voltage under charge reaches 4.2 V, then 4.2 V until the
    current falls under 0.75 A. All times are simulated seconds."""

    CELLS, CAPACITY_AH, R_CELL_OHM = 6, 7.5, 0.004
    CHARGE_A, CV_V, CUTOFF_A = 6.0, 4.2, 0.75

    def __init__(self, soc, flight_a, ground_a):
        self.soc, self.flight_a, self.ground_a = soc, flight_a, ground_a
        self.current_a = 0.0  # positive: discharging
        self.drawn_mah = 0.0
        self.charger = "idle"  # idle, cc, cv, complete
        self.session_ah = 0.0
        self.lock = threading.Lock()

    def step(self, dt_s, armed, in_air, contact_mohm):
        with self.lock:
            if armed:
                self.charger = "idle"
                self.current_a = self.flight_a if in_air else self.ground_a
            elif self.charger in ("cc", "cv"):
                r = self.R_CELL_OHM + contact_mohm / 1000.0 / self.CELLS
                v = ocv(self.soc)
                i = self.CHARGE_A
                if self.charger == "cc" and v + i * r >= self.CV_V:
                    self.charger = "cv"
                if self.charger == "cv":
                    i = min(self.CHARGE_A, max(0.0, (self.CV_V - v) / r))
                    if i < self.CUTOFF_A:
                        self.charger, i = "complete", 0.0
                self.current_a = -i
                self.session_ah += i * dt_s / 3600.0
            else:
                self.current_a = 0.0
            self.soc = min(1.0, max(0.0, self.soc - self.current_a * dt_s / 3600.0 / self.CAPACITY_AH))
            if self.current_a > 0:
                self.drawn_mah += self.current_a * dt_s / 3.6

    def cell_v(self):
        return ocv(self.soc) - self.current_a * self.R_CELL_OHM


class BatteryFeed(threading.Thread):
    """Steps the pack in simulated time and tells PX4 of it ten times a
    wall second: BATTERY_STATUS as PX4's own system from another component,
    on its ground-station link (PX4's receiver takes such a message as an
    external battery, `MavlinkReceiver::handle_message_battery_status`)."""

    def __init__(self, ground, pack, speed, contact_mohm, px4_port):
        super().__init__(daemon=True)
        self.c = m.mavutil.mavlink_connection(f"udpout:127.0.0.1:{px4_port}", source_system=ground.sysid,
                                              source_component=m.mav.MAV_COMP_ID_BATTERY)
        self.ground, self.pack, self.speed, self.contact_mohm = ground, pack, speed, contact_mohm
        self.stop = False
        self.trace = []  # (wall s, soc, current A, charger) every 10 wall seconds

    def run(self):
        # PX4 answers on a UDP link whoever spoke to it first: the ground
        # station must be its partner before this speaks (it is, once the
        # truth it asked for comes in).
        while not self.stop and self.ground.truth is None:
            time.sleep(0.1)
        last = t0 = time.time()
        next_trace = 0.0
        while not self.stop:
            now = time.time()
            with self.ground.lock:
                armed, landed = self.ground.armed, self.ground.landed
            in_air = landed not in (None, m.mav.MAV_LANDED_STATE_ON_GROUND)
            self.pack.step((now - last) * self.speed, armed, in_air, self.contact_mohm)
            last = now
            with self.pack.lock:
                mv = int(self.pack.cell_v() * 1000)
                soc, cur, mah, chg = self.pack.soc, self.pack.current_a, self.pack.drawn_mah, self.pack.charger
            # PX4's receiver stores this field unscaled and its own stream
            # then multiplies it by 100: 25 comes back to GUARD as 25.00 C.
            self.c.mav.battery_status_send(0, m.mav.MAV_BATTERY_FUNCTION_ALL, m.mav.MAV_BATTERY_TYPE_LIPO, 25,
                                           [mv] * Pack.CELLS + [65535] * 4, int(cur * 100), int(mah), -1,
                                           int(round(soc * 100)))
            if now - t0 >= next_trace:
                self.trace.append((round(now - t0), round(soc, 3), round(cur, 2), chg))
                next_trace += 10.0
            time.sleep(0.1)


class Dock(threading.Thread):
    """The dock controller's side of the line protocol, on a TCP port; its
    charger charges `pack`."""

    def __init__(self, ground, pack, pad, speed, contact_m, contact_mohm):
        super().__init__(daemon=True)
        self.ground, self.pack, self.pad, self.speed = ground, pack, pad, speed
        self.contact_m, self.contact_mohm = contact_m, contact_mohm
        self.srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.srv.bind(("127.0.0.1", 0))
        self.srv.listen(1)
        self.srv.settimeout(0.2)
        self.port = self.srv.getsockname()[1]
        self.stop = False
        self.sessions = 0
        self.completed = 0
        self.last_state = "idle"

    def contacts(self):
        """The skids on the contacts, by the truth alone (50 Hz): within
        --contact-m of the pad, down on it and still. (PX4's armed and
        landed words reach the ground station at 1 Hz, late: contacts
        judged by them were still open when GUARD heard the touchdown.)"""
        with self.ground.lock:
            t, v = self.ground.truth, self.ground.truth_vel
        if not t or abs(t[2] - self.pad[2]) > 0.1 or math.sqrt(sum(x * x for x in v)) > 0.2:
            return False
        e, n = m.to_local((self.pad[0], self.pad[1]), t[0], t[1])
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
            with self.pack.lock:
                while b"\n" in buf:
                    line, buf = buf.split(b"\n", 1)
                    line = line.strip()
                    if line == b"CHARGE START" and closed and self.pack.charger in ("idle", "complete"):
                        self.pack.charger, self.pack.session_ah = "cc", 0.0
                        self.sessions += 1
                    elif line == b"CHARGE STOP":
                        self.pack.charger = "idle"
                if not closed and self.pack.charger != "idle":
                    self.pack.charger = "idle"
                state, ah, v = self.pack.charger, self.pack.session_ah, self.pack.cell_v()
            if time.time() >= next_status:
                if state == "complete" and self.last_state != "complete":
                    self.completed += 1
                self.last_state = state
                line = dock_status_line(closed, self.contact_mohm if closed else None, state, v, ah, Pack.CELLS)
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


def pads():
    """The farm's docks in the order of their ids (S1, S2), as (lat, lon,
    alt): PX4's home for each drone; the altitude is SIH's ground."""
    with open(m.FARM) as f:
        gj = json.load(f)
    st = sorted((ft["properties"]["id"], ft["geometry"]["coordinates"]) for ft in gj["features"]
                if ft["properties"].get("role") == "station")
    return [(lat, lon, m.HOME[2]) for _, (lon, lat) in st]


class Drone:
    """One drone of the night: its PX4 instance, ground station, pack,
    battery feed, relay, dock, config and service."""

    def __init__(self, a, i, out):
        self.i, self.pad, self.out = i, pads()[i], out
        self.px4 = self.ground = self.relay = self.dock = self.feed = self.guard = None
        self.touchdowns, self.soc_at, self.rss = [], [], []
        self.was_armed = False
        self.log_pos, self.nights_done, self.asleep = 0, 0, False
        self.records = os.path.join(out, "records")
        os.makedirs(self.records, exist_ok=True)
        open(os.path.join(out, "guard.log"), "w").close()
        for f in glob.glob(os.path.join(self.records, "*")):
            os.remove(f)

    def start_px4(self, a):
        self.px4 = m.start_px4(a.rootfs, self.out, a.speed, self.i, self.pad)
        stopped = m.px4_cmd(a.rootfs, "px4-battery_simulator", "stop", instance=self.i)
        if stopped.returncode != 0:
            raise RuntimeError(f"PX4's battery simulator did not stop: {(stopped.stdout + stopped.stderr).strip()}")
        for k, v in [("COM_OBL_RC_ACT", 3), ("COM_LOW_BAT_ACT", 3), ("EKF2_ACC_NOISE", 1.0),
                     ("EKF2_GYR_NOISE", 0.1), ("SIM_BAT_ENABLE", 0)]:
            m.px4_param(a.rootfs, k, v, self.i)

    def start_links(self, a):
        self.ground = m.Ground(self.i)
        self.ground.start()
        self.pack = Pack(a.start_soc, Pack.CAPACITY_AH * 60.0 / a.flight_min, 1.0)
        self.feed = BatteryFeed(self.ground, self.pack, a.speed, a.contact_mohm, 18570 + self.i)
        self.feed.start()
        port = m.free_port()
        self.relay = m.Relay(port, self.i)
        self.relay.start()
        self.dock = Dock(self.ground, self.pack, self.pad, a.speed, a.contact_m, a.contact_mohm)
        self.dock.start()
        self.cfg = os.path.join(self.out, "guard.toml")
        with open(self.cfg, "w") as f:
            scenario = f'scenario = "{os.path.abspath(a.scenario)}"\n' if a.scenario else ""
            deer = f"deer_seed = {a.deer_seed}\ndeer_date = \"{a.deer_date}\"\n" if a.deer_seed is not None else ""
            if a.deer_seed is not None and a.deer_render:
                deer += "deer_render = true\n"
            f.write(f"""[farm]
map = "{m.FARM}"
drone = {self.i + 1}
drones = {a.drones}
{scenario}
[link]
url = "udpin:127.0.0.1:{port}"
signing = false
connect_timeout_s = 60.0
system_id = {self.i + 1}

[dock]
url = "tcp:127.0.0.1:{self.dock.port}"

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
{deer}""")

    def start_service(self, binary, nights):
        self.log = open(os.path.join(self.out, "guard.log"), "a")
        self.guard = subprocess.Popen([binary, "run", self.cfg, "--nights", str(nights)], stdout=self.log,
                                      stderr=subprocess.STDOUT, cwd=m.REPO)

    def nights_over(self):
        """Nights the service's log says are over, and whether it sleeps
        after the last of them (the log read on from where it was last)."""
        with open(os.path.join(self.out, "guard.log"), "rb") as f:
            f.seek(self.log_pos)
            data = f.read()
        data = data[:data.rfind(b"\n") + 1]  # whole lines only
        self.log_pos += len(data)
        for line in data.decode(errors="replace").splitlines():
            if "is over:" in line:
                self.nights_done, self.asleep = self.nights_done + 1, False
            elif "sleeping until" in line and self.nights_done:
                self.asleep = True
        return self.nights_done, self.asleep

    def watch(self):
        """A look at the truth: a touchdown (by the disarming) and the pack."""
        with self.ground.lock:
            armed, t = self.ground.armed, self.ground.truth
        if self.was_armed and not armed and t:
            e, n = m.to_local((self.pad[0], self.pad[1]), t[0], t[1])
            self.touchdowns.append(round(math.hypot(e, n), 3))
        if armed != self.was_armed:
            self.soc_at.append(("armed" if armed else "disarmed", round(self.pack.soc, 3)))
        self.was_armed = armed

    def report(self, binary):
        r = {"drone": self.i + 1}
        r["guard_exit"] = self.guard.returncode
        r["rss_kb_first_last"] = [self.rss[0], self.rss[-1]] if self.rss else None
        r["rss_kb_max"] = max((k for _, k in self.rss if k), default=None)
        r["rss_kb_every_30_s"] = self.rss
        r["touchdowns_from_pad_m"] = self.touchdowns
        r["within_10_cm"] = sum(1 for d in self.touchdowns if d <= 0.10)
        r["dock_charge_sessions"] = self.dock.sessions
        r["dock_charges_completed"] = self.dock.completed
        r["pack_soc_at_arm_and_disarm"] = self.soc_at
        r["pack_every_10_s"] = self.feed.trace
        nights = []
        for log_path in sorted(glob.glob(os.path.join(self.records, "*.jsonl"))):
            ev = [json.loads(x) for x in open(log_path)]
            n = lambda name: sum(1 for e in ev if e.get("event") == name)  # noqa: E731
            rec = log_path[:-len(".jsonl")] + ".mcap"
            rep = subprocess.run([binary, "replay", rec], capture_output=True, text=True, cwd=m.REPO)
            nights.append({"log": os.path.basename(log_path), "took_off": n("took_off"), "landed": n("landed"),
                           "docked": n("docked"), "charge_started": n("charge_started"),
                           "charge_complete": n("charge_complete"),
                           "charge_not_started": n("charge_not_started"), "laps": n("lap_complete"),
                           "takeovers": n("takeover"), "landed_away": n("landed_away"),
                           "deer_confirmed": n("deer_confirmed"),
                           "deterrence_flights": n("deterrence_started"),
                           "declined_known_clutter": sum(1 for e in ev if e.get("event") == "deterrence_declined"
                                                         and e.get("reason") == "known_clutter"),
                           "nothing_there": n("nothing_there"),
                           "docking_abandoned": n("docking_abandoned"),
                           "replay_same": "calls replayed: the same" in rep.stdout})
        r["nights"] = nights
        with open(os.path.join(self.out, "guard.log"), errors="replace") as f:
            r["simulated_world"] = [ln.split("simulated world: ", 1)[1].strip() for ln in f
                                    if "patrol frames," in ln or "in view rendered" in ln]
        r["pass"] = bool(nights and all(x["took_off"] > 0 and x["docked"] > 0 and x["replay_same"]
                                        and x["landed_away"] == 0 and x["docking_abandoned"] == 0
                                        for x in nights)
                         and self.guard.returncode == 0)
        return r

    def stop(self):
        for t in (self.dock, self.feed):
            if t:
                t.stop = True
        m.shut_down(self.ground, self.relay, self.guard, self.px4)


def separation(drones):
    """The distance between the first two drones by the truth, metres (3D),
    whether both are in the air, and where each is ([e, n, up] from S1's
    pad); None before both are heard."""
    pos = []
    for d in drones[:2]:
        with d.ground.lock:
            t, landed = d.ground.truth, d.ground.landed
        if not t:
            return None
        e, n = m.to_local((m.HOME[0], m.HOME[1]), t[0], t[1])
        pos.append((e, n, t[2], landed not in (None, m.mav.MAV_LANDED_STATE_ON_GROUND)))
    (e0, n0, u0, air0), (e1, n1, u1, air1) = pos
    where = [[round(e0, 1), round(n0, 1), round(u0 - m.HOME[2], 1)], [round(e1, 1), round(n1, 1), round(u1 - m.HOME[2], 1)]]
    return math.sqrt((e0 - e1) ** 2 + (n0 - n1) ** 2 + (u0 - u1) ** 2), air0 and air1, where


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rootfs", default=os.environ.get("PX4_SITL_ROOTFS"))
    ap.add_argument("--guard", default=os.path.join(m.REPO, "target", "release", "guard"))
    ap.add_argument("--out", default=os.path.join(m.REPO, "out", "px4-night"))
    ap.add_argument("--speed", type=float, default=2.0,
                    help="PX4's speed factor (the tag camera's frames are capped by simulated time; 4 has flown a whole night)")
    ap.add_argument("--night-h", type=float, default=1.0)
    ap.add_argument("--day-h", type=float, default=0.1)
    ap.add_argument("--nights", type=int, default=1)
    ap.add_argument("--drones", type=int, default=1, choices=[1, 2],
                    help="2: two PX4 instances, each with its own service, dock and part of the plan")
    ap.add_argument("--kill-by-day", action="store_true",
                    help="kill -9 the service once, while it sleeps after the first night, and start it again")
    ap.add_argument("--sim-camera", default="night")
    ap.add_argument("--flight-min", type=float, default=20.0,
                    help="minutes of flight that empty a full pack (simulated)")
    ap.add_argument("--start-soc", type=float, default=1.0)
    ap.add_argument("--contact-m", type=float, default=0.25)
    ap.add_argument("--contact-mohm", type=float, default=21.0)
    ap.add_argument("--scenario", help="the service's scenario ([farm] scenario)")
    ap.add_argument("--deer-seed", type=int,
                    help="a hardware-in-the-loop twin: the twin's deer of this seed in the patrol camera ([sim] deer_seed)")
    ap.add_argument("--deer-date", default="2025-07-01", help="the twin's night the deer come from")
    ap.add_argument("--deer-render", action="store_true",
                    help="with --deer-seed: the deer rendered into the patrol camera and run through the detector ([sim] deer_render)")
    a = ap.parse_args()
    if not a.rootfs:
        print("skipped: PX4_SITL_ROOTFS is not set (scripts/px4/px4_sitl_build.sh builds PX4 SITL)")
        return 0
    os.makedirs(a.out, exist_ok=True)
    r = {"speed": a.speed, "night_h": a.night_h, "day_h": a.day_h, "nights": a.nights, "drones": a.drones,
         "sim_camera": a.sim_camera, "flight_min": a.flight_min, "start_soc": a.start_soc,
         "scenario": a.scenario, "deer_seed": a.deer_seed, "deer_date": a.deer_date,
         "deer_render": a.deer_render}
    drones = [Drone(a, i, a.out if a.drones == 1 else os.path.join(a.out, f"drone-{i + 1}"))
              for i in range(a.drones)]
    try:
        for d in drones:
            d.start_px4(a)
        for d in drones:
            d.start_links(a)
        # The night runs a copy, so that a build meanwhile leaves it alone.
        binary = os.path.join(a.out, "guard")
        shutil.copy2(a.guard, binary)
        t0 = time.time()
        for d in drones:
            d.start_service(binary, a.nights)
        closest, closest_air = None, None
        killed = []  # (wall s, drone) of the kills by day
        limit = (a.night_h + a.day_h) * a.nights * 3600 / a.speed + 600
        next_rss = time.time() + 10
        while any(d.guard.poll() is None for d in drones) and time.time() - t0 < limit:
            time.sleep(0.2)
            for d in drones:
                d.watch()
            if len(drones) == 2:
                sep = separation(drones)
                if sep:
                    dist, both_air, where = sep
                    if closest is None or dist < closest[0]:
                        closest = (dist, round(time.time() - t0), where)
                    if both_air and (closest_air is None or dist < closest_air[0]):
                        closest_air = (dist, round(time.time() - t0), where)
            for d in drones:
                if not a.kill_by_day or d.i in [k for _, k in killed]:
                    continue
                done, asleep = d.nights_over()
                if asleep and done < a.nights:
                    d.guard.kill()  # SIGKILL
                    d.guard.wait()
                    killed.append((round(time.time() - t0), d.i))
                    d.rss.append((round(time.time() - t0), None))
                    time.sleep(2)
                    d.start_service(binary, a.nights - done)
            if time.time() >= next_rss:
                for d in drones:
                    d.rss.append((round(time.time() - t0), rss_kb(d.guard.pid)))
                next_rss = time.time() + 30
        for d in drones:
            if d.guard.poll() is None:
                d.guard.kill()
                d.guard.wait()
        r["wall_s"] = round(time.time() - t0)
        r["killed_by_day_at_wall_s"] = [t for t, _ in killed]
        if len(drones) == 2:
            # (metres, wall s, [[e, n, up] of each drone from S1's pad])
            r["closest"] = closest and (round(closest[0], 2), *closest[1:])
            r["closest_both_in_air"] = closest_air and (round(closest_air[0], 2), *closest_air[1:])
        r["per_drone"] = [d.report(binary) for d in drones]
        r["pass"] = all(x["pass"] for x in r["per_drone"])
    except Exception as ex:
        r["error"] = str(ex)
        r["pass"] = False
    finally:
        for d in drones:
            d.stop()
    print(json.dumps(r, indent=1), flush=True)
    with open(os.path.join(a.out, "night.json"), "w") as f:
        json.dump(r, f, indent=1)
    return 0 if r["pass"] else 1


if __name__ == "__main__":
    sys.exit(main())
