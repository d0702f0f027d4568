#!/usr/bin/env python3
"""A test vehicle that answers as PX4 does, built on pymavlink (an
independent MAVLink implementation): heartbeats with PX4's custom modes,
COMMAND_ACK for every COMMAND_LONG, arming, NAV_TAKEOFF, OFFBOARD only with
setpoints already streaming (armed on the ground it then climbs to the
setpoint, as PX4 does; a fall-back to AUTO.LOITER when they stop),
position-setpoint following with simple kinematics, NAV_LAND with disarm on
touchdown, the fence mission protocol, and a battery that drains in flight
and charges on the pad (standing in for the dock).

Faults for tests: --reject-first DO_SET_MODE (or any command's name)
refuses the first such command (TEMPORARILY_REJECTED); --link-loss-at T
--link-loss-for D goes silent and deaf for D simulated seconds, T after the
first take-off (NAV_TAKEOFF, or OFFBOARD taken on the ground).

PX4's failsafes that matter for GUARD's takeover rules, as PX4 shows them
(HEARTBEAT custom mode and system_status CRITICAL, STATUSTEXT, and PX4's
events: EVENT messages with PX4's ids, the FNV-1a hash of the event's name,
and its arguments):
--gps-loss-at T --gps-loss-for D drops the fix; 5 s later (EKF2_NOAID_TOUT)
PX4 descends blind where it is (AUTO.LAND) and disarms on the ground.
--battery-failsafe-pct P returns home (AUTO.RTL) and lands once, the first
time the battery falls to P in flight (COM_LOW_BAT_ACT 3).
--pilot-at T: a pilot takes the sticks (POSCTL), flies home and lands.
Like PX4, the vehicle accepts OFFBOARD and arming whenever it could: what a
companion does then shows in --report, a JSON file rewritten on every
change (failsafe, OFFBOARD switches and arming while PX4 or the pilot had
the vehicle, where it came down).

Like PX4 SITL it sends the simulator's truth (HIL_STATE_QUATERNION) to a
companion that asks for it (MAV_CMD_SET_MESSAGE_INTERVAL, id 115).
--gps-bias-m E,N puts its position estimate (what it flies by and reports)
that far off the truth, growing in over the first 20 s of flight: a precision landing must find the pad anyway. The
report's "touchdowns" say where every landing ended, by the truth.
--velocity-bias-mps A biases its velocity estimate against the truth by a
slow swing of A m/s (as PX4 SITL's EKF2 is, by up to 0.9 m/s): velocity
setpoints are flown in that estimate (followed with a 0.4 s lag, as PX4
does), so the truth moves at the estimate's velocity minus the bias, while
the position estimate follows the truth. Told to go
down (0.55 m/s or faster) while on the ground, it disarms a second later, as
PX4's land detector does in OFFBOARD.

Time runs --speed times faster than the wall clock, as PX4 SITL's speed
factor; `guard fly --time-scale` must be the same.
"""
import argparse
import json
import math
import os
import socket
import sys
import time

os.environ["MAVLINK20"] = "1"  # PX4 speaks MAVLink 2; so must the test vehicle.
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

from px4_events import send_event  # noqa: E402  (PX4's EVENT message)

# The parameters GUARD's doctor reads, at GUARD's set-up (PX4's defaults
# but for the two failsafe actions and the IMU noise SIH needs); INT32
# ones go byte-wise in PARAM_VALUE's float, as PX4 sends them.
PARAMS = {"COM_OBL_RC_ACT": (3, "i"), "COM_LOW_BAT_ACT": (3, "i"), "GF_ACTION": (2, "i"),
          "COM_OF_LOSS_T": (1.0, "f"), "COM_DISARM_PRFLT": (10.0, "f"),
          "EKF2_ACC_NOISE": (1.0, "f"), "EKF2_GYR_NOISE": (0.1, "f")}

PX4_MAIN = {"POSCTL": 3, "AUTO": 4, "OFFBOARD": 6}
PX4_AUTO = {"TAKEOFF": 2, "LOITER": 3, "RTL": 5, "LAND": 6}

# --start: the state a (re)started GUARD finds the vehicle in: armed?,
# main mode, sub mode, who has it, and whether it is at --start-at (else on
# the pad).
START_STATES = {
    "pad": (False, "POSCTL", 0, None, False),
    "armed-pad": (True, "AUTO", "LOITER", None, False),
    "offboard": (True, "OFFBOARD", 0, None, True),
    "hold": (True, "AUTO", "LOITER", "hold", True),
    "rtl": (True, "AUTO", "RTL", "rtl", True),
    "land": (True, "AUTO", "LAND", "failsafe", True),
    "pilot": (True, "POSCTL", 0, "pilot", True),
    "away": (False, "AUTO", "LOITER", None, True),
}


def dock_status_line(contacts, mohm, charger, cell_v, ah, cells=6):
    """The dock controller's STATUS line (`adapters/src/dock.rs`'s protocol):
    `mohm` None when the contacts are open."""
    volts = ",".join(f"{cell_v:.3f}" for _ in range(cells))
    ohms = "-" if mohm is None else f"{mohm:.1f}"
    return (f"STATUS contacts={1 if contacts else 0} mohm={ohms} charger={charger} cells={volts} "
            f"temp_c=25.0 fuse=0 ah={ah:.3f}\n")


def custom_mode(main, sub=0):
    return (main << 16) | (sub << 24)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--home", default="44.9,-93.0,250.0")
    ap.add_argument("--cruise", type=float, default=5.0)
    ap.add_argument("--drain-pct-per-min", type=float, default=6.0)
    ap.add_argument("--charge-pct-per-min", type=float, default=60.0)
    ap.add_argument("--reject-first", default="")
    ap.add_argument("--link-loss-at", type=float, default=-1.0)
    ap.add_argument("--link-loss-for", type=float, default=0.0)
    ap.add_argument("--max-wall-s", type=float, default=600.0)
    ap.add_argument("--gps-loss-at", type=float, default=-1.0)
    ap.add_argument("--gps-loss-for", type=float, default=0.0)
    ap.add_argument("--battery-failsafe-pct", type=float, default=-1.0)
    ap.add_argument("--pilot-at", type=float, default=-1.0)
    ap.add_argument("--report", default="")
    ap.add_argument("--gps-bias-m", default="0,0", help="estimate minus truth, east,north metres")
    ap.add_argument("--velocity-bias-mps", type=float, default=0.0,
                    help="the velocity estimate's swing against the truth, m/s")
    ap.add_argument("--dock-port", type=int, default=0, help="also be the dock controller (line protocol) on this TCP port")
    ap.add_argument("--start", default="pad", choices=sorted(START_STATES),
                    help="the state GUARD finds the vehicle in when it starts (its start-up rules)")
    ap.add_argument("--start-at", default="20,80,15", help="north,east,up metres from home for --start states away from the pad")
    ap.add_argument("--offboard-loss-s", type=float, default=0.5,
                    help="setpoints missed this long in OFFBOARD make PX4 hold (COM_OF_LOSS_T)")
    ap.add_argument("--preflight-disarm-s", type=float, default=-1.0,
                    help="armed on the ground this long without taking off, PX4 disarms (COM_DISARM_PRFLT; -1: never)")
    ap.add_argument("--silent-for", type=float, default=0.0, help="say nothing for this long at start (no link)")
    ap.add_argument("--param", action="append", default=[],
                    help="NAME=VALUE: a PX4 parameter as PARAM_REQUEST_READ reads it (repeatable)")
    a = ap.parse_args()
    params = dict(PARAMS)
    for kv in a.param:
        k, v = kv.split("=", 1)
        kind = params.get(k, (0, "f"))[1]
        params[k] = (int(float(v)) if kind == "i" else float(v), kind)
    lat0, lon0, alt0 = (float(x) for x in a.home.split(","))
    bias_e, bias_n = (float(x) for x in a.gps_bias_m.split(","))
    m_per_deg_lat = 111_132.0
    m_per_deg_lon = 111_320.0 * math.cos(math.radians(lat0))

    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{a.port}", source_system=1, source_component=1, dialect="common"
    )
    conn.mav.srcSystem = 1
    conn.mav.srcComponent = 1
    m = conn.mav

    t = 0.0  # simulated seconds
    gps_lost_since = None
    armed = False
    mode = custom_mode(PX4_MAIN["POSCTL"])
    pos = [0.0, 0.0, 0.0]  # NED
    sp = None
    sp_vel = None  # a velocity setpoint replaces the position one
    sp_time = -1e9
    est_vel = [0.0, 0.0, 0.0]  # the velocity estimate, NED
    pushing_s = 0.0  # told to go down while on the ground, seconds
    takeoff_alt = 0.0
    land_xy = [0.0, 0.0]
    battery = 100.0
    first_takeoff = None
    rejected = set()
    uploads = {}  # mission type -> [count, received]
    st_armed, st_main, st_sub, st_owner, st_away = START_STATES[a.start]
    armed = st_armed
    mode = custom_mode(PX4_MAIN[st_main], PX4_AUTO.get(st_sub, 0) if st_sub else 0)
    if st_away:
        n0, e0, up0 = (float(x) for x in a.start_at.split(","))
        pos = [n0, e0, -up0 if armed else 0.0]
    land_xy = [pos[0], pos[1]]
    armed_on_ground_s = 0.0
    # Setpoints a companion sent into the start's OFFBOARD before PX4's
    # offboard-loss failsafe took it (a restarted GUARD must send none).
    start_offboard = a.start == "offboard"
    if start_offboard:
        sp_time = 0.0  # the old process's last setpoint: just now

    next_hb = next_pos = next_slow = next_truth = 0.0
    truth_every = 0.0  # seconds between HIL_STATE_QUATERNION, 0: not asked
    wall0 = time.time()
    last_wall = wall0

    dock_srv = dock = None
    dock_buf = b""
    charging = False
    session_ah = 0.0
    next_dock = 0.0
    if a.dock_port:
        dock_srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        dock_srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        dock_srv.bind(("127.0.0.1", a.dock_port))
        dock_srv.listen(1)
        dock_srv.setblocking(False)

    def silent():
        if t < a.silent_for:
            return True
        if first_takeoff is None or a.link_loss_at < 0:
            return False
        s = first_takeoff + a.link_loss_at
        return s <= t < s + a.link_loss_for

    def ack(cmd, result):
        m.command_ack_send(cmd, result)

    # PX4's own flight (failsafe or pilot): who has the vehicle, and what a
    # companion did meanwhile.
    owner = st_owner  # None (the companion), "failsafe", "pilot", "hold" or "rtl"
    failsafe = False
    battery_failsafe_done = False
    report = {"takeovers": [], "offboard_while_taken": 0, "arms_after_field_landing": 0,
              "landed": [], "touchdowns": [], "final": None,
              # The longest wait between two setpoints while armed in
              # OFFBOARD, simulated seconds (PX4 holds after 0.5 s).
              "setpoint_gap_max_s": 0.0,
              "start": a.start, "setpoints_before_failsafe": 0}
    was_armed = False
    down_in_field = False

    def write_report():
        if not a.report:
            return
        report["final"] = {"north_m": pos[0], "east_m": pos[1], "up_m": -pos[2], "armed": armed,
                           "mode": mode, "owner": owner}
        tmp = a.report + ".tmp"
        with open(tmp, "w") as f:
            json.dump(report, f)
        os.replace(tmp, a.report)

    event_seq = 0

    def px4_event(name, args=b""):
        nonlocal event_seq
        event_seq = (event_seq + 1) & 0xFFFF
        send_event(conn, name, args, int(t * 1000), event_seq)

    def take(who, new_mode, text, critical, event=None):
        nonlocal owner, failsafe, mode
        owner, failsafe, mode = who, critical, new_mode
        if event:
            px4_event(*event)
        if text:
            m.statustext_send(mav.MAV_SEVERITY_CRITICAL, text.encode()[:50])
        report["takeovers"].append({"t": t, "by": who, "mode": new_mode, "text": text})
        print(f"sim t={t:.1f}: {who} takes the vehicle ({text or new_mode})", flush=True)
        write_report()

    def gps_lost():
        if first_takeoff is None or a.gps_loss_at < 0:
            return False
        s = first_takeoff + a.gps_loss_at
        return s <= t < s + a.gps_loss_for

    write_report()  # the state it starts in, before anything changes
    while time.time() - wall0 < a.max_wall_s:
        now = time.time()
        dt = (now - last_wall) * a.speed
        last_wall = now
        t += dt
        quiet = silent()

        # Incoming.
        while True:
            msg = conn.recv_match(blocking=False)
            if msg is None:
                break
            if quiet:
                continue
            typ = msg.get_type()
            if typ == "COMMAND_LONG":
                c = msg.command
                name = mav.enums["MAV_CMD"][c].name.replace("MAV_CMD_", "") if c in mav.enums["MAV_CMD"] else str(c)
                if name == a.reject_first and name not in rejected:
                    rejected.add(name)
                    ack(c, mav.MAV_RESULT_TEMPORARILY_REJECTED)
                    print(f"sim t={t:.1f}: rejected {name} once", flush=True)
                    continue
                if c == mav.MAV_CMD_COMPONENT_ARM_DISARM:
                    fence = uploads.get(mav.MAV_MISSION_TYPE_FENCE, [0, 0])
                    if msg.param1 > 0.5 and fence[1] < fence[0]:
                        ack(c, mav.MAV_RESULT_DENIED)
                    elif msg.param1 > 0.5 and (mode >> 16) & 0xFF == PX4_MAIN["OFFBOARD"] and t - sp_time >= 1.0:
                        # PX4 disarmed in OFFBOARD arms only with setpoints flowing.
                        ack(c, mav.MAV_RESULT_TEMPORARILY_REJECTED)
                    else:
                        armed = msg.param1 > 0.5
                        if armed and down_in_field:
                            report["arms_after_field_landing"] += 1
                            write_report()
                        ack(c, mav.MAV_RESULT_ACCEPTED)
                elif c == mav.MAV_CMD_NAV_TAKEOFF:
                    if not armed:
                        ack(c, mav.MAV_RESULT_DENIED)
                    else:
                        takeoff_alt = msg.param7 - alt0
                        mode = custom_mode(PX4_MAIN["AUTO"], PX4_AUTO["TAKEOFF"])
                        if first_takeoff is None:
                            first_takeoff = t
                        ack(c, mav.MAV_RESULT_ACCEPTED)
                elif c == mav.MAV_CMD_DO_SET_MODE:
                    if int(msg.param2) == PX4_MAIN["OFFBOARD"]:
                        if t - sp_time < 1.0 and armed and not gps_lost():
                            if owner is not None:
                                report["offboard_while_taken"] += 1
                                print(f"sim t={t:.1f}: OFFBOARD taken back from {owner}", flush=True)
                            owner, failsafe = None, False
                            mode = custom_mode(PX4_MAIN["OFFBOARD"])
                            if first_takeoff is None and pos[2] > -0.5:
                                first_takeoff = t
                            write_report()
                            ack(c, mav.MAV_RESULT_ACCEPTED)
                        else:
                            ack(c, mav.MAV_RESULT_TEMPORARILY_REJECTED)
                    else:
                        ack(c, mav.MAV_RESULT_UNSUPPORTED)
                elif c == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                    if armed:
                        mode = custom_mode(PX4_MAIN["AUTO"], PX4_AUTO["RTL"])
                        owner = owner or "rtl"
                        ack(c, mav.MAV_RESULT_ACCEPTED)
                    else:
                        ack(c, mav.MAV_RESULT_DENIED)
                elif c == mav.MAV_CMD_SET_MESSAGE_INTERVAL and int(msg.param1) == 115:
                    truth_every = msg.param2 / 1e6 if msg.param2 > 0 else 0.0
                    ack(c, mav.MAV_RESULT_ACCEPTED)
                elif c == mav.MAV_CMD_NAV_LAND:
                    mode = custom_mode(PX4_MAIN["AUTO"], PX4_AUTO["LAND"])
                    if not (math.isnan(msg.param5) or math.isnan(msg.param6)):
                        land_xy = [(msg.param5 - lat0) * m_per_deg_lat, (msg.param6 - lon0) * m_per_deg_lon]
                    else:
                        land_xy = [pos[0], pos[1]]
                    ack(c, mav.MAV_RESULT_ACCEPTED)
                else:
                    ack(c, mav.MAV_RESULT_ACCEPTED)
            elif typ == "PARAM_REQUEST_READ":
                name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else msg.param_id.decode().rstrip("\x00")
                if name in params:
                    import struct
                    v, kind = params[name]
                    names = sorted(params)
                    if kind == "i":
                        fv = struct.unpack("<f", struct.pack("<i", v))[0]
                        ptype = mav.MAV_PARAM_TYPE_INT32
                    else:
                        fv, ptype = float(v), mav.MAV_PARAM_TYPE_REAL32
                    m.param_value_send(name.encode(), fv, ptype, len(names), names.index(name))
            elif typ == "SET_POSITION_TARGET_LOCAL_NED":
                if msg.type_mask & 0b111 == 0b111:
                    # Position ignored: a velocity setpoint (NED, m/s).
                    sp_vel = [msg.vx, msg.vy, msg.vz]
                else:
                    sp, sp_vel = [msg.x, msg.y, msg.z], None
                if start_offboard and (mode >> 16) & 0xFF == PX4_MAIN["OFFBOARD"]:
                    report["setpoints_before_failsafe"] += 1
                if armed and (mode >> 16) & 0xFF == PX4_MAIN["OFFBOARD"] and sp_time > 0:
                    report["setpoint_gap_max_s"] = max(report["setpoint_gap_max_s"], t - sp_time)
                sp_time = t
            elif typ == "MISSION_COUNT":
                kind = msg.mission_type
                uploads[kind] = [msg.count, 0]
                if msg.count:
                    m.mission_request_int_send(msg.get_srcSystem(), msg.get_srcComponent(), 0, kind)
            elif typ == "MISSION_ITEM_INT" and msg.mission_type in uploads:
                kind = msg.mission_type
                n, got = uploads[kind]
                if msg.seq == got:
                    got += 1
                    uploads[kind][1] = got
                    if got < n:
                        m.mission_request_int_send(msg.get_srcSystem(), msg.get_srcComponent(), got, kind)
                    else:
                        m.mission_ack_send(msg.get_srcSystem(), msg.get_srcComponent(), mav.MAV_MISSION_ACCEPTED, kind)
                        print(f"sim t={t:.1f}: upload of {n} items (type {kind}) accepted", flush=True)

        # PX4's failsafes and the pilot.
        in_air = armed and pos[2] < -0.5
        if in_air and gps_lost() and owner != "failsafe" and gps_lost_since is not None and t - gps_lost_since >= 5.0:
            land_xy = [pos[0], pos[1]]
            take("failsafe", custom_mode(PX4_MAIN["AUTO"], PX4_AUTO["LAND"]), "Failsafe activated", True)
        if (in_air and a.battery_failsafe_pct >= 0 and not battery_failsafe_done
                and battery <= a.battery_failsafe_pct):
            battery_failsafe_done = True
            # As PX4 1.17 says it: a tab-ended STATUSTEXT naming nothing,
            # and commander_failsafe_enter (mode, action RTL, cause low battery).
            rtl = custom_mode(PX4_MAIN["AUTO"], PX4_AUTO["RTL"])
            take("failsafe", rtl, "Failsafe activated\t", True,
                 ("commander_failsafe_enter", rtl.to_bytes(4, "little") + bytes([6, 3])))
        if in_air and a.pilot_at >= 0 and first_takeoff is not None and owner != "pilot" and t >= first_takeoff + a.pilot_at:
            a.pilot_at = -1.0
            take("pilot", custom_mode(PX4_MAIN["POSCTL"]), "", False, ("commander_rc_override",))
        gps_lost_since = (gps_lost_since if gps_lost_since is not None else t) if gps_lost() else None

        # PX4's preflight disarm (COM_DISARM_PRFLT): armed on the ground,
        # not climbing.
        climbing = (mode >> 16) & 0xFF == PX4_MAIN["OFFBOARD"] or mode == custom_mode(PX4_MAIN["AUTO"], PX4_AUTO["TAKEOFF"])
        armed_on_ground_s = armed_on_ground_s + dt if (armed and pos[2] > -0.05 and not climbing) else 0.0
        if a.preflight_disarm_s >= 0 and armed_on_ground_s >= a.preflight_disarm_s:
            armed, armed_on_ground_s = False, 0.0
            print(f"sim t={t:.1f}: disarmed on the ground (preflight disarm)", flush=True)

        # Kinematics.
        main_mode = (mode >> 16) & 0xFF
        sub = (mode >> 24) & 0xFF
        vel_bias = (a.velocity_bias_mps * math.sin(t / 1.3), a.velocity_bias_mps * math.cos(t / 1.7))
        before = list(pos)
        flew_velocity = False
        def move_to(target, vmax_xy, vmax_z):
            dx, dy, dz = target[0] - pos[0], target[1] - pos[1], target[2] - pos[2]
            dxy = math.hypot(dx, dy)
            step = vmax_xy * dt
            if dxy > step:
                pos[0] += dx / dxy * step
                pos[1] += dy / dxy * step
            else:
                pos[0], pos[1] = target[0], target[1]
            stepz = vmax_z * dt
            pos[2] += max(-stepz, min(stepz, dz))
        if armed and main_mode == PX4_MAIN["AUTO"] and sub == PX4_AUTO["TAKEOFF"]:
            move_to([pos[0], pos[1], -takeoff_alt], 0.0, 3.0)
            if abs(pos[2] + takeoff_alt) < 0.05:
                mode = custom_mode(PX4_MAIN["AUTO"], PX4_AUTO["LOITER"])
        elif armed and main_mode == PX4_MAIN["OFFBOARD"]:
            if t - sp_time > a.offboard_loss_s:
                # Offboard lost (COM_OF_LOSS_T): PX4 holds.
                start_offboard = False
                mode = custom_mode(PX4_MAIN["AUTO"], PX4_AUTO["LOITER"])
                owner = "hold"
                report["takeovers"].append({"t": t, "by": "hold", "mode": mode, "text": ""})
                write_report()
            elif sp_vel is not None:
                # Flown in the biased velocity estimate, which follows the
                # setpoint with PX4's lag (about 0.4 s); on the ground the
                # vehicle does not slide.
                k = min(1.0, dt / 0.4)
                est_vel = [est_vel[i] + (sp_vel[i] - est_vel[i]) * k for i in range(3)]
                if pos[2] < -0.01:
                    pos[0] += (est_vel[0] - vel_bias[0]) * dt
                    pos[1] += (est_vel[1] - vel_bias[1]) * dt
                pos[2] = min(pos[2] + est_vel[2] * dt, 0.0)
                flew_velocity = True
                # PX4's land detector: pushed down on the ground, it disarms.
                pushing_s = pushing_s + dt if (pos[2] >= -0.01 and sp_vel[2] >= 0.55) else 0.0
                if pushing_s >= 1.0:
                    armed, pushing_s = False, 0.0
                    print(f"sim t={t:.1f}: landed under offboard control", flush=True)
            elif sp is not None:
                move_to(sp, a.cruise * 1.6, 3.0)
        elif armed and owner in ("pilot", "failsafe", "rtl") and (
                main_mode == PX4_MAIN["POSCTL"] or (main_mode == PX4_MAIN["AUTO"] and sub == PX4_AUTO["RTL"])):
            # The pilot, or PX4's return: home at the same height, then down.
            if math.hypot(pos[0], pos[1]) > 0.01:
                move_to([0.0, 0.0, pos[2]], a.cruise, 3.0)
            else:
                move_to([0.0, 0.0, 0.0], 0.0, 1.0)
                if pos[2] >= -0.01:
                    pos[2] = 0.0
                    armed = False
        elif armed and main_mode == PX4_MAIN["AUTO"] and sub == PX4_AUTO["LAND"]:
            move_to([land_xy[0], land_xy[1], 0.0], 0.5, 1.0)
            if pos[2] >= -0.01:
                pos[2] = 0.0
                armed = False
                mode = custom_mode(PX4_MAIN["AUTO"], PX4_AUTO["LOITER"])
        if not flew_velocity and dt > 0:
            est_vel = [(pos[0] - before[0]) / dt + vel_bias[0], (pos[1] - before[1]) / dt + vel_bias[1],
                       (pos[2] - before[2]) / dt]
        if owner is not None and not armed and pos[2] >= -0.01:
            where = math.hypot(pos[0], pos[1])
            report["landed"].append({"t": t, "by": owner, "from_home_m": where})
            print(f"sim t={t:.1f}: landed by {owner}, {where:.1f} m from home", flush=True)
            down_in_field = where > 2.0
            owner, failsafe = None, False
            write_report()
        on_ground = pos[2] >= -0.05 and not armed
        # The estimate's error grows in over the first 20 s of flight (it is
        # zero where the estimator started, on the pad).
        k = 0.0 if first_takeoff is None else min(1.0, (t - first_takeoff) / 20.0)
        truth_ne = (pos[0] - k * bias_n, pos[1] - k * bias_e)
        on_pad = on_ground and math.hypot(*truth_ne) < 0.5
        if was_armed and not armed and on_ground:
            report["touchdowns"].append({"t": t, "from_pad_m": math.hypot(*truth_ne),
                                         "east_m": truth_ne[1], "north_m": truth_ne[0]})
            write_report()
        was_armed = armed
        if armed:
            battery = max(0.0, battery - a.drain_pct_per_min * dt / 60.0)
        elif on_ground and (charging if dock_srv else True) and on_pad:
            gain = min(100.0 - battery, a.charge_pct_per_min * dt / 60.0)
            battery += gain
            session_ah += gain / 100.0 * 7.5

        # The dock controller's side of the line protocol.
        if dock_srv is not None:
            if dock is None:
                try:
                    dock, _ = dock_srv.accept()
                    dock.setblocking(False)
                except BlockingIOError:
                    pass
            if dock is not None:
                try:
                    data = dock.recv(4096)
                    if data == b"":
                        dock = None
                    dock_buf += data or b""
                except BlockingIOError:
                    pass
                while b"\n" in dock_buf:
                    line, dock_buf = dock_buf.split(b"\n", 1)
                    line = line.strip()
                    if line == b"CHARGE START" and on_pad:
                        charging, session_ah = True, 0.0
                    elif line == b"CHARGE STOP":
                        charging = False
                if not on_pad:
                    charging = False
                if dock is not None and t >= next_dock:
                    state = "idle"
                    if charging:
                        state = "complete" if battery >= 100.0 else ("cv" if battery > 95.0 else "cc")
                    line = dock_status_line(on_pad, 21.0 if on_pad else None, state, 3.7 + 0.005 * battery,
                                            session_ah)
                    try:
                        dock.sendall(line.encode())
                    except OSError:
                        dock = None
                    next_dock = t + 0.5

        # Outgoing.
        if not quiet:
            if t >= next_hb:
                base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
                status = mav.MAV_STATE_CRITICAL if failsafe else (mav.MAV_STATE_ACTIVE if armed else mav.MAV_STATE_STANDBY)
                m.heartbeat_send(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, base, mode, status)
                next_hb = t + 1.0
            if t >= next_pos:
                tb = int(t * 1000) & 0xFFFFFFFF
                m.local_position_ned_send(tb, pos[0], pos[1], pos[2], *est_vel)
                lat = lat0 + pos[0] / m_per_deg_lat
                lon = lon0 + pos[1] / m_per_deg_lon
                m.global_position_int_send(tb, int(lat * 1e7), int(lon * 1e7), int((alt0 - pos[2]) * 1000), int(-pos[2] * 1000), 0, 0, 0, 0)
                m.attitude_send(tb, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # facing north
                next_pos = t + 0.1
            if truth_every > 0 and t >= next_truth:
                tlat = lat0 + truth_ne[0] / m_per_deg_lat
                tlon = lon0 + truth_ne[1] / m_per_deg_lon
                m.hil_state_quaternion_send(int(t * 1e6), [1.0, 0.0, 0.0, 0.0], 0, 0, 0, int(tlat * 1e7),
                                            int(tlon * 1e7), int((alt0 - pos[2]) * 1000), 0, 0, 0, 0, 0, 0, 0, 0)
                next_truth = t + truth_every
            if t >= next_slow:
                # As PX4 says it: on the ground, armed or not.
                landed = mav.MAV_LANDED_STATE_ON_GROUND if pos[2] >= -0.05 else mav.MAV_LANDED_STATE_IN_AIR
                m.extended_sys_state_send(mav.MAV_VTOL_STATE_MC, landed)
                m.system_time_send(int(time.time() * 1e6), int(t * 1000) & 0xFFFFFFFF)
                cells = [int(3700 + 5 * battery)] * 6 + [65535] * 4
                m.battery_status_send(0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 2500, cells, 1500 if armed else -500, -1, -1, int(battery))
                if gps_lost():
                    m.gps_raw_int_send(int(t * 1e6), 0, 0, 0, 0, 65535, 65535, 0, 0, 0)
                else:
                    m.gps_raw_int_send(int(t * 1e6), 6, int(lat0 * 1e7), int(lon0 * 1e7), int(alt0 * 1000), 5, 8, 0, 0, 20)
                next_slow = t + 0.5
        time.sleep(0.005)
    write_report()
    return 0


if __name__ == "__main__":
    sys.exit(main())
