#!/usr/bin/env python3
"""GUARD's fault matrix against the real PX4 autopilot (SITL, SIH physics).

For each row: a clean PX4 SITL is started with its home on the paper
farm's station S1, `guard fly` flies one lap of the farm through a UDP relay
(GUARD <-> relay <-> PX4's onboard link, on loopback), and at a set time
after take-off a fault is injected: PX4 parameters (`px4-param`), PX4's
failure injection (`px4-failure`), the relay dropping or answering
packets, or a second MAVLink client on PX4's ground-station link (a pilot
on virtual sticks, an operator changing modes). That client also records
the simulator's ground truth (HIL_STATE_QUATERNION), PX4's modes, arming,
landed state and STATUSTEXT.

Each row is judged from that independent record and from GUARD's event
log: the vehicle ends on the ground, disarmed, inside the farm's boundary
(shapely); no mode flip-flop (at most one switch back to OFFBOARD after the
fault, and only where GUARD's rules allow one); no take-off after PX4 put
the drone down; the event log names the fault, PX4's action and GUARD's
answer. Results go to OUT/matrix.json and OUT/matrix.md.

  scripts/px4/px4_fault_matrix.py --rootfs $PX4_SITL_ROOTFS [--rows gps_loss,pilot]

PX4 is never part of GUARD; build it with scripts/px4/px4_sitl_build.sh.
"""
import argparse
import json
import math
import os
import select
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mav  # noqa: E402
from shapely.geometry import Point, shape  # noqa: E402

import px4_events  # noqa: E402,F401  (teaches pymavlink PX4's EVENT message)

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
FARM = os.path.join(REPO, "fixtures", "farms", "guard-paper.geojson")
HOME = (44.85534978360412, -92.81667167329292, 280.0)  # S1

# PX4 custom modes (main << 16 | sub << 24).
POSCTL = 3 << 16
OFFBOARD = 6 << 16
LOITER = (4 << 16) | (3 << 24)
RTL = (4 << 16) | (5 << 24)
LAND = (4 << 16) | (6 << 24)

# row: what is done, when (s after take-off), how many switches back to
# OFFBOARD GUARD's rules allow, and the cause GUARD's event log must name
# (or_fault: GUARD's own fault where there is no takeover; flies: whether
# the vehicle leaves the ground at all).
ROWS = {
    "gps_loss": dict(what="GPS lost for 30 s (SIM_GPS_USED 0)", at=60, reengage=0, cause="position_loss"),
    "gps_noise": dict(what="noisy GPS for 30 s: 4 m of noise, eph 6 m (HIL_GPS from the truth, SIM_GPS_USED 0)",
                      at=60, reengage=0, cause="position_loss", or_fault="gps_degraded"),
    "gps_drift": dict(what="drifting GPS for 40 s: walks 0.5 m/s east, eph 0.8 m (HIL_GPS from the truth)",
                      at=60, reengage=0, cause=None),
    "link_loss": dict(what="GUARD-PX4 link dropped for 20 s (relay)", at=60, reengage=1, cause="link_loss"),
    "link_loss_hold": dict(what="GUARD-PX4 link dropped for 20 s, COM_OBL_RC_ACT 5 (hold)", at=60, reengage=1,
                           cause="link_loss"),
    "link_loss_return": dict(what="GUARD-PX4 link dropped for 20 s, COM_OBL_RC_ACT 3 (GUARD's set-up)", at=60,
                             reengage=0, cause="link_loss"),
    "link_loss_climb": dict(what="GUARD-PX4 link dropped for 20 s in the climb (2 s after lift-off), COM_OBL_RC_ACT 3",
                            at=2, reengage=0, cause="link_loss"),
    "battery": dict(what="battery failsafe: BAT_CRIT_THR 0.5, COM_LOW_BAT_ACT 3, SIM_BAT_DRAIN 400 s", at=0,
                    reengage=0, cause="low_battery"),
    "battery_failure": dict(what="px4-failure battery off (SYS_FAILURE_EN 1)", at=60, reengage=0,
                            cause="low_battery"),
    "geofence": dict(what="PX4's fence tighter than the plan: GF_MAX_HOR_DIST 60 m", at=0, reengage=0,
                     cause="geofence"),
    # GUARD takes off under OFFBOARD: every switch refused, the vehicle never
    # leaves the ground, and GUARD says its take-off was refused.
    "refused_offboard": dict(what="every OFFBOARD switch refused (relay answers TEMPORARILY_REJECTED)", at=0,
                             reengage=0, cause=None, or_fault="command_rejected", flies=False),
    "pilot": dict(what="a pilot takes the sticks (POSCTL from a second client), holds 20 s, lands where it is",
                  at=60, reengage=0, cause="pilot"),
    "operator": dict(what="an operator switches to HOLD, then RTL, from a second client", at=60, reengage=0,
                     cause="operator"),
}

# The rows whose fault is the relay dropping GUARD's link to PX4.
LINK_ROWS = ("link_loss", "link_loss_hold", "link_loss_return", "link_loss_climb")


def log(*a):
    print(time.strftime("%H:%M:%S"), *a, flush=True)


class Relay(threading.Thread):
    """PX4's onboard link (PX4 instance i sends to 14540 + i) to GUARD
    (udpin on `guard_port`)."""

    def __init__(self, guard_port, instance=0):
        super().__init__(daemon=True)
        self.px4_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.px4_side.bind(("127.0.0.1", 14540 + instance))
        self.px4_side.setblocking(False)
        self.guard_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.guard_side.bind(("127.0.0.1", 0))
        self.guard_side.setblocking(False)
        self.guard = ("127.0.0.1", guard_port)
        self.px4 = None
        self.drop = False
        self.refuse_offboard = False
        self.refused = 0
        self.offboard_requests = []  # wall times of GUARD's DO_SET_MODE OFFBOARD
        self.stop = False
        self.parser = mav.MAVLink(None)
        self.parser.robust_parsing = True
        self.fake = mav.MAVLink(None, srcSystem=instance + 1, srcComponent=1)

    def run(self):
        while not self.stop:
            ready, _, _ = select.select([self.px4_side, self.guard_side], [], [], 0.05)
            for sock in ready:
                while True:
                    try:
                        data, addr = sock.recvfrom(65536)
                    except (BlockingIOError, socket.timeout):
                        break
                    if sock is self.px4_side:
                        self.px4 = addr
                        if not self.drop:
                            self.guard_side.sendto(data, self.guard)
                    elif not self.drop and self.px4 is not None:
                        if self.intercept(data):
                            continue
                        self.px4_side.sendto(data, self.px4)

    def intercept(self, data):
        """Notes GUARD's requests for OFFBOARD; refuses them as PX4 would
        when told to."""
        try:
            msgs = self.parser.parse_buffer(data) or []
        except Exception:
            return False
        for m in msgs:
            if m.get_type() == "COMMAND_LONG" and m.command == mav.MAV_CMD_DO_SET_MODE and int(m.param2) == 6:
                if m.confirmation == 0:
                    self.offboard_requests.append(time.time())
                if not self.refuse_offboard:
                    continue
                ack = self.fake.command_ack_encode(m.command, mav.MAV_RESULT_TEMPORARILY_REJECTED)
                self.guard_side.sendto(ack.pack(self.fake), self.guard)
                self.refused += 1
                return True
        return False


class Ground(threading.Thread):
    """A second MAVLink client on PX4's ground-station link: the record, and
    the pilot's and operator's hands. Instance 0 is heard where PX4 sends
    (14550); another instance's link (PX4 instances all send to 14550) is
    called at its own port, 18570 + i, so that this is its partner."""

    def __init__(self, instance=0):
        super().__init__(daemon=True)
        url = "udpin:127.0.0.1:14550" if instance == 0 else f"udpout:127.0.0.1:{18570 + instance}"
        self.c = mavutil.mavlink_connection(url, source_system=250, source_component=190)
        self.sysid = instance + 1
        self.t0 = time.time()
        self.mode = None
        self.armed = False
        self.landed = None
        self.truth = None  # (lat, lon, alt)
        self.truth_vel = (0.0, 0.0, 0.0)  # (vn, ve, vd) m/s
        self.track = []  # (t, lat, lon) of the truth, twice a second
        self.truth_seen = 0
        self.modes = []  # (t, mode, armed)
        self.arms = []  # (t, armed)
        self.texts = []
        self.events = []  # (t, id) of PX4's EVENT messages
        self.sticks = None  # (x, y, z, r) to send at 20 Hz
        self.stop = False
        self.lock = threading.Lock()

    def now(self):
        return time.time() - self.t0

    def send_mode(self, custom):
        main, sub = (custom >> 16) & 0xFF, (custom >> 24) & 0xFF
        self.c.mav.command_long_send(self.sysid, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, main, sub, 0, 0, 0, 0)

    def run(self):
        next_hb = next_req = next_sticks = 0.0
        while not self.stop:
            now = time.time()
            if now >= next_hb:
                self.c.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                next_hb = now + 1.0
            if now >= next_req and now - self.truth_seen > 2.0:
                self.c.mav.command_long_send(self.sysid, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 115, 20000, 0, 0,
                                             0, 0, 0)
                next_req = now + 2.0
            if self.sticks is not None and now >= next_sticks:
                x, y, z, r = self.sticks
                self.c.mav.manual_control_send(self.sysid, x, y, z, r, 0)
                next_sticks = now + 0.05
            m = self.c.recv_match(blocking=True, timeout=0.05)
            if m is None or m.get_srcSystem() != self.sysid:
                continue
            typ = m.get_type()
            with self.lock:
                if typ == "HEARTBEAT" and m.get_srcComponent() == 1:
                    armed = bool(m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
                    if m.custom_mode != self.mode or armed != self.armed:
                        self.mode = m.custom_mode
                        self.modes.append((self.now(), m.custom_mode, armed))
                    if armed != self.armed:
                        self.armed = armed
                        self.arms.append((self.now(), armed))
                elif typ == "EXTENDED_SYS_STATE":
                    self.landed = m.landed_state
                elif typ == "HIL_STATE_QUATERNION":
                    self.truth = (m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0)
                    self.truth_vel = (m.vx / 100.0, m.vy / 100.0, m.vz / 100.0)
                    if not self.track or self.now() - self.track[-1][0] >= 0.5:
                        self.track.append((self.now(), self.truth[0], self.truth[1]))
                    self.truth_seen = time.time()
                elif typ == "STATUSTEXT":
                    self.texts.append((self.now(), m.text))
                elif typ == "EVENT":
                    self.events.append((self.now(), m.id))


class GpsFeed(threading.Thread):
    """A GPS receiver that lies: HIL_GPS at 10 Hz from the simulator's truth
    plus white noise and a steady drift east, sent as PX4's own system on
    its ground-station link (PX4 takes HIL_GPS there with MAV_USEHILGPS 1).
    Velocities stay true, as a receiver's Doppler velocities would."""

    def __init__(self, ground, noise_m, eph_m, drift_mps):
        super().__init__(daemon=True)
        self.c = mavutil.mavlink_connection("udpout:127.0.0.1:18570", source_system=1, source_component=220)
        self.ground = ground
        self.noise_m, self.eph_m, self.drift_mps = noise_m, eph_m, drift_mps
        self.sent = 0
        self.stop = False

    def run(self):
        import random
        rnd = random.Random(7)
        t0 = time.time()
        while not self.stop:
            with self.ground.lock:
                truth, vel = self.ground.truth, self.ground.truth_vel
            if truth is not None:
                lat, lon, alt = truth
                e = self.drift_mps * (time.time() - t0) + rnd.gauss(0, self.noise_m)
                n = rnd.gauss(0, self.noise_m)
                lat += n / 111_132.0
                lon += e / (111_320.0 * math.cos(math.radians(lat)))
                vn, ve, vd = vel
                self.c.mav.hil_gps_send(int(time.time() * 1e6), 3, int(lat * 1e7), int(lon * 1e7), int(alt * 1000),
                                        int(self.eph_m * 100), int(self.eph_m * 150), int(math.hypot(vn, ve) * 100),
                                        int(vn * 100), int(ve * 100), int(vd * 100), 65535, 10)
                self.sent += 1
            time.sleep(0.1)


def px4_param(rootfs, name, value, instance=0):
    """Sets a parameter on the running PX4 (instance); raises, naming it,
    when PX4 refused it (`px4-param` exits 0 even for a name PX4 does not
    know; it says nothing when the value is already set)."""
    r = subprocess.run(["../bin/px4-param", "--instance", str(instance), "set", name, str(value)], cwd=rootfs,
                       capture_output=True, text=True, timeout=20)
    said = (r.stdout + r.stderr).strip()
    if r.returncode != 0 or "ERROR" in said:
        raise RuntimeError(f"PX4 did not take the parameter {name} = {value}: {said or 'no answer'}")


def px4_cmd(rootfs, *args, instance=0):
    return subprocess.run(["../bin/" + args[0], "--instance", str(instance), *args[1:]], cwd=rootfs,
                          capture_output=True, text=True, timeout=20)


def start_px4(rootfs, out, speed, instance=0, home=HOME):
    """Starts PX4 SITL (SIH) at `home`; instance i > 0 works in rootfs/i,
    on its own ports, as MAVLink system i + 1, logging to OUT/px4-i.log."""
    work = rootfs if instance == 0 else os.path.join(rootfs, str(instance))
    os.makedirs(work, exist_ok=True)
    for f in os.listdir(work):
        if f.startswith("parameters") or f == "dataman":
            os.remove(os.path.join(work, f))
    env = dict(os.environ, PX4_SYS_AUTOSTART="10040", PX4_SIM_MODEL="sihsim_quadx", PX4_SIMULATOR="sihsim",
               PX4_HOME_LAT=str(home[0]), PX4_HOME_LON=str(home[1]), PX4_HOME_ALT=str(home[2]))
    if speed != 1:
        env["PX4_SIM_SPEED_FACTOR"] = str(speed)
    log_path = os.path.join(out, "px4.log" if instance == 0 else f"px4-{instance}.log")
    f = open(log_path, "w")
    cmd = ["../bin/px4", "-d"] if instance == 0 else ["../bin/px4", "-i", str(instance), "-d"]
    p = subprocess.Popen(cmd, cwd=rootfs, env=env, stdout=f, stderr=subprocess.STDOUT,
                         stdin=subprocess.DEVNULL, start_new_session=True)
    t0 = time.time()
    while time.time() - t0 < 90:
        with open(log_path) as g:
            if "Ready for takeoff" in g.read():
                return p
        time.sleep(0.5)
    raise RuntimeError(f"PX4 (instance {instance}) did not get ready for take-off within 90 s")


def stop(p):
    if p and p.poll() is None:
        try:
            os.killpg(p.pid, signal.SIGTERM)
            p.wait(timeout=10)
        except Exception:
            os.killpg(p.pid, signal.SIGKILL)


def to_local(farm_frame, lat, lon):
    lat0, lon0 = farm_frame
    return ((lon - lon0) * 111_320.0 * math.cos(math.radians(lat0)), (lat - lat0) * 111_132.0)


def run_row(name, a):
    row = ROWS[name]
    out = os.path.join(a.out, name)
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    log(f"== {name}: {row['what']}")
    px4 = guard = None
    relay = ground = None
    result = {"row": name, "fault": row["what"]}
    try:
        px4 = start_px4(a.rootfs, out, a.speed)
        # Parameters that shape the row, set before flight.
        if name in ("link_loss_return", "link_loss_climb"):
            px4_param(a.rootfs, "COM_OBL_RC_ACT", 3)
        if name == "link_loss_hold":
            px4_param(a.rootfs, "COM_OBL_RC_ACT", 5)
        if name == "battery":
            for k, v in [("COM_LOW_BAT_ACT", 3), ("BAT_LOW_THR", 0.6), ("BAT_CRIT_THR", 0.5),
                         ("BAT_EMERGEN_THR", 0.05), ("SIM_BAT_MIN_PCT", 5), ("SIM_BAT_DRAIN", 400)]:
                px4_param(a.rootfs, k, v)
        if name == "battery_failure":
            px4_param(a.rootfs, "SYS_FAILURE_EN", 1)
        if name == "geofence":
            px4_param(a.rootfs, "GF_MAX_HOR_DIST", 60)
        ground = Ground()
        ground.start()
        gport = free_port()
        relay = Relay(gport)
        relay.refuse_offboard = name == "refused_offboard"
        relay.start()
        events = os.path.join(out, "events.jsonl")
        cmd = [a.guard, "fly", "--link", f"udpin:127.0.0.1:{gport}", "--farm", FARM, "--no-signing",
               "--laps", "1", "--window-h", "1", "--time-scale", str(a.speed), "--connect-timeout-s", "60",
               "--log", events]
        gerr = open(os.path.join(out, "guard.log"), "w")
        guard = subprocess.Popen(cmd, stdout=gerr, stderr=subprocess.STDOUT, cwd=REPO)
        feed = None
        t_air = None
        fault_at = None
        fault_end = None
        phase = 0
        deadline = time.time() + a.row_timeout_s / 1.0
        while time.time() < deadline and guard.poll() is None:
            time.sleep(0.2)
            with ground.lock:
                in_air = ground.landed == mav.MAV_LANDED_STATE_IN_AIR
            if t_air is None and in_air:
                t_air = time.time()
                log(f"   airborne; fault in {row['at']} s (sim)")
            if t_air is None:
                continue
            el = (time.time() - t_air) * a.speed
            if phase == 0 and el >= row["at"]:
                phase = 1
                fault_at = ground.now()
                log(f"   fault: {row['what']}")
                if name == "gps_loss":
                    px4_param(a.rootfs, "SIM_GPS_USED", 0)
                    fault_end = el + 30
                elif name in ("gps_noise", "gps_drift"):
                    # The lying receiver takes over from SIH's.
                    noisy = name == "gps_noise"
                    feed = GpsFeed(ground, 4.0 if noisy else 0.2, 6.0 if noisy else 0.8, 0.0 if noisy else 0.5)
                    px4_param(a.rootfs, "MAV_USEHILGPS", 1)
                    feed.start()
                    time.sleep(1.0)
                    px4_param(a.rootfs, "SIM_GPS_USED", 0)
                    fault_end = el + (30 if noisy else 40)
                elif name in LINK_ROWS:
                    relay.drop = True
                    fault_end = el + 20
                elif name == "battery_failure":
                    r = px4_cmd(a.rootfs, "px4-failure", "battery", "-i", "0", "off")
                    result["failure_cmd"] = (r.stdout + r.stderr).strip()[-200:]
                elif name == "pilot":
                    ground.sticks = (0, 0, 500, 0)
                    time.sleep(1.0)
                    ground.send_mode(POSCTL)
                    fault_end = el + 20
                elif name == "operator":
                    ground.send_mode(LOITER)
                    fault_end = el + 20
            if phase == 1 and fault_end is not None and el >= fault_end:
                phase = 2
                if name == "gps_loss":
                    px4_param(a.rootfs, "SIM_GPS_USED", 10)
                elif feed is not None:
                    px4_param(a.rootfs, "SIM_GPS_USED", 10)
                    time.sleep(2.0)
                    feed.stop = True
                    result["hil_gps_sent"] = feed.sent
                    px4_param(a.rootfs, "MAV_USEHILGPS", 0)
                elif name in LINK_ROWS:
                    relay.drop = False
                elif name == "pilot":
                    # The pilot lands it where it is.
                    threading.Thread(target=pilot_lands, args=(ground,), daemon=True).start()
                elif name == "operator":
                    ground.send_mode(RTL)
                log("   fault ends")
        if guard.poll() is None:
            log("   guard fly still running at the row's time limit: stopping it")
            # SIGTERM: a SIGINT is ignored where the matrix runs in the background.
            guard.send_signal(signal.SIGTERM)
            try:
                guard.wait(timeout=10)
            except subprocess.TimeoutExpired:
                guard.kill()
        # Let PX4 finish what it is doing (a landing under way), up to 90 s.
        wait_landed(ground, 90 / a.speed + 30)
        time.sleep(1)
        result.update(judge(name, row, ground, relay, events, guard.returncode, fault_at, t_air is not None,
                            px4_event_names(a.rootfs)))
    except Exception as e:  # a row that cannot run says why
        result["error"] = str(e)
        result["pass"] = False
    finally:
        shut_down(ground, relay, guard, px4)
    log(f"   {'PASS' if result.get('pass') else 'FAIL'}: {result.get('summary', result.get('error'))}")
    with open(os.path.join(out, "result.json"), "w") as f:
        json.dump(result, f, indent=2)
    return result


def wait_landed(ground, limit_s):
    """Waits until PX4 is on the ground and disarmed, at most `limit_s`, and
    a second more for its last messages."""
    t0 = time.time()
    while time.time() - t0 < limit_s:
        with ground.lock:
            if not ground.armed and ground.landed == mav.MAV_LANDED_STATE_ON_GROUND:
                break
        time.sleep(0.5)
    time.sleep(1)


def shut_down(ground, relay, guard, px4):
    """Stops a run's recorder, relay, `guard fly` and PX4 (any may be None)."""
    if ground:
        ground.stop = True
    if relay:
        relay.stop = True
    if guard and guard.poll() is None:
        guard.kill()
    stop(px4)
    time.sleep(1)


def pilot_lands(ground):
    """Virtual sticks: hold where it is, then throttle down until landed."""
    t0 = time.time()
    ground.sticks = (0, 0, 0, 0)
    while time.time() - t0 < 180:
        with ground.lock:
            if ground.landed == mav.MAV_LANDED_STATE_ON_GROUND and not ground.armed:
                break
        time.sleep(0.2)


def px4_event_names(rootfs):
    """PX4's own event metadata (its build's all_events.json): id -> name."""
    path = os.path.join(rootfs, "..", "events", "all_events.json")
    names = {}
    try:
        with open(path) as f:
            comps = json.load(f)["components"]
    except (OSError, ValueError, KeyError):
        return names
    for comp, c in comps.items():
        for group in c.get("event_groups", {}).values():
            for sub, e in group.get("events", {}).items():
                names[(int(comp) << 24) | int(sub)] = e["name"]
    return names


def judge(name, row, g, relay, events, rc, fault_at, flew, event_names):
    with g.lock:
        track = list(g.track)
        px4_events = list(g.events)
        modes = list(g.modes)
        arms = list(g.arms)
        texts = list(g.texts)
        truth = g.truth
        armed = g.armed
        landed = g.landed
    r = {"guard_exit": rc, "px4_texts": [t for _, t in texts][-12:]}
    ev = []
    if os.path.exists(events):
        with open(events) as f:
            ev = [json.loads(l) for l in f if l.strip()]
    # A takeover, and its cause as PX4 named it later (takeover_named).
    r["takeovers"] = [{k: e.get(k) for k in ("cause", "mode", "answer")} for e in ev if e.get("event") == "takeover"]
    r["named_later"] = [{k: e.get(k) for k in ("cause", "answer")} for e in ev if e.get("event") == "takeover_named"]
    r["guard_faults"] = sorted({e.get("fault") for e in ev if e.get("event") == "fault"})
    r["reengaged"] = sum(1 for e in ev if e.get("event") == "reengaged")
    r["asked_return"] = sum(1 for e in ev if e.get("event") == "asked_return")
    r["landed_away"] = [e for e in ev if e.get("event") == "landed_away"]
    names = {m: n for m, n in [(POSCTL, "POSCTL"), (OFFBOARD, "OFFBOARD"), (LOITER, "AUTO.LOITER"), (RTL, "AUTO.RTL"),
                                (LAND, "AUTO.LAND"), ((4 << 16) | (2 << 24), "AUTO.TAKEOFF"), (2 << 16, "ALTCTL"),
                                ((4 << 16) | (1 << 24), "AUTO.READY")]}
    if row["at"] == 0 and fault_at is not None:
        # A fault that is there from the start shows when PX4 first leaves
        # GUARD's OFFBOARD while armed.
        seen = False
        for t, m, armed_then in modes:
            if m == OFFBOARD and armed_then:
                seen = True
            elif seen and armed_then:
                fault_at = t
                break
    after = [(round(t, 1), names.get(m, hex(m)), armed_then) for t, m, armed_then in modes
             if fault_at is not None and t >= fault_at - 1]
    # What PX4 did: its modes while armed (after a disarm PX4 shows the mode
    # it would go back to, which nobody flies).
    flown = [m for _, m, armed_then in after if armed_then]
    r["modes_after_fault"] = [m for i, m in enumerate(flown) if i == 0 or flown[i - 1] != m]
    # Until the vehicle is next on the ground: a later flight is a new one.
    down = next((t for t, m, armed_then in after if not armed_then and t >= (fault_at or 0)), float("inf"))
    fault_wall = g.t0 + fault_at if fault_at is not None else float("inf")
    requests = sum(1 for t in relay.offboard_requests if fault_wall <= t < g.t0 + down)
    entries = sum(1 for i, (t, m, armed_then) in enumerate(after)
                  if m == "OFFBOARD" and armed_then and t < down and (i == 0 or after[i - 1][1] != "OFFBOARD"))
    r["guard_offboard_requests_after_fault"] = requests
    r["offboard_entries_armed_after_fault"] = entries
    # A refused request changes nothing; elsewhere a request is a switch.
    offboard_after = entries if name == "refused_offboard" else max(requests, entries)
    r["offboard_switches_after_fault"] = offboard_after
    # Take-offs after a landing PX4 made away from the pad.
    # PX4's events around the fault, named by PX4's metadata (not GUARD's).
    skip = ("commander_arming_check_summary", "commander_health_summary")
    r["px4_events_after_fault"] = [event_names.get(i, hex(i)) for t, i in px4_events
                                   if fault_at is not None and t >= fault_at - 5 and
                                   event_names.get(i) not in skip][:20]
    r["px4_events_seen"] = len(px4_events)
    r["final_truth"] = truth
    inside = None
    on_ground = (not armed) and landed == mav.MAV_LANDED_STATE_ON_GROUND
    if truth:
        with open(FARM) as f:
            gj = json.load(f)
        boundary = next(shape(ft["geometry"]) for ft in gj["features"] if ft["properties"].get("role") == "boundary")
        inside = boundary.contains(Point(truth[1], truth[0]))
        # Inside all along, not only at the end (a drifting estimate flies
        # the vehicle where it does not know it is).
        outside = [t for t, lat, lon in track if not boundary.contains(Point(lon, lat))]
        r["seconds_outside_boundary"] = round(0.5 * len(outside), 1)
        inside = inside and not outside
        e, n = to_local((HOME[0], HOME[1]), truth[0], truth[1])
        r["final_from_pad_m"] = round(math.hypot(e, n), 2)
    r["on_ground_disarmed"] = on_ground
    r["inside_boundary"] = inside
    rearms = 0
    if fault_at is not None:
        disarmed_at = [t for t, a in arms if not a and t >= fault_at]
        if disarmed_at:
            first_down = disarmed_at[0]
            rearms = sum(1 for t, a in arms if a and t > first_down)
    r["arms_after_first_landing"] = rearms
    causes = [t["cause"] for t in r["takeovers"]] + [t["cause"] for t in r["named_later"]]
    # A row with no cause: PX4 takes nothing, so GUARD records no takeover.
    # A row may instead be answered by GUARD's own fault without a takeover
    # (PX4 flies on; GUARD holds).
    r["cause_named"] = row["cause"] in causes if row["cause"] else not causes
    if row.get("or_fault") and not causes:
        r["cause_named"] = row["or_fault"] in r["guard_faults"]
    named = r["cause_named"]
    flipflop_ok = offboard_after <= row["reengage"]
    relaunch_ok = not (r["landed_away"] and rearms > 0)
    flew_ok = flew == row.get("flies", True)
    r["pass"] = bool(flew_ok and on_ground and inside and flipflop_ok and relaunch_ok and named)
    r["summary"] = (
        f"{'on ground' if on_ground else 'NOT on ground'}, {'inside' if inside else 'OUTSIDE'} the boundary"
        f" (outside {r.get('seconds_outside_boundary', '?')} s), "
        f"{r.get('final_from_pad_m', '?')} m from the pad; OFFBOARD switches after the fault {offboard_after} "
        f"(allowed {row['reengage']}); re-arms after landing {rearms}; takeovers {r['takeovers']}; guard exit {rc}"
    )
    return r


def free_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def table(results):
    lines = ["| fault | PX4's action (modes while armed) | GUARD's answer | end (ground truth) | OFFBOARD after the fault | `guard fly` | verdict |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    exits = {0: "0 (stopped on the pad)", 3: "3 (put down away)", -2: "stopped at the row's limit",
             -15: "stopped at the row's limit"}
    for r in results:
        modes = " > ".join(r.get("modes_after_fault", [])) or "-"
        ans = "; ".join(f"{t['cause']}: {t['answer']}" for t in r.get("takeovers", []) + r.get("named_later", [])) or (
            "no takeover (" + ", ".join(x for x in r.get("guard_faults", []) if x) + ")")
        end = (f"{'ground' if r.get('on_ground_disarmed') else 'AIR'}, "
               f"{'inside' if r.get('inside_boundary') else 'OUTSIDE'}, {r.get('final_from_pad_m', '?')} m from the pad"
               if "error" not in r else r["error"])
        ff = (f"asked {r.get('guard_offboard_requests_after_fault', '?')}, "
              f"entered {r.get('offboard_entries_armed_after_fault', '?')}; re-armed {r.get('arms_after_first_landing', '?')}")
        ex = exits.get(r.get("guard_exit"), str(r.get("guard_exit")))
        lines.append(f"| {r['fault']} | {modes} | {ans} | {end} | {ff} | {ex} | {'pass' if r.get('pass') else 'FAIL'} |")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rootfs", default=os.environ.get("PX4_SITL_ROOTFS"))
    ap.add_argument("--guard", default=os.path.join(REPO, "target", "release", "guard"))
    ap.add_argument("--out", default=os.path.join(REPO, "out", "px4-matrix"))
    ap.add_argument("--rows", default=",".join(ROWS))
    ap.add_argument("--speed", type=float, default=1.0, help="PX4_SIM_SPEED_FACTOR and guard's --time-scale")
    ap.add_argument("--row-timeout-s", type=float, default=600.0, help="wall-clock limit of one row")
    a = ap.parse_args()
    if not a.rootfs or not os.path.isdir(a.rootfs):
        print("px4_fault_matrix: skipped: PX4_SITL_ROOTFS is not set (build PX4 with scripts/px4/px4_sitl_build.sh)")
        return 0
    a.rootfs = os.path.abspath(a.rootfs)
    rows = [r for r in a.rows.split(",") if r]
    bad = [r for r in rows if r not in ROWS]
    if bad:
        print(f"px4_fault_matrix: unknown row(s) {bad}; rows are {list(ROWS)}", file=sys.stderr)
        return 2
    os.makedirs(a.out, exist_ok=True)
    results = []
    for r in rows:
        results.append(run_row(r, a))
        with open(os.path.join(a.out, "matrix.json"), "w") as f:
            json.dump(results, f, indent=2)
        with open(os.path.join(a.out, "matrix.md"), "w") as f:
            f.write(table(results))
    print(table(results))
    return 0 if all(r.get("pass") for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
