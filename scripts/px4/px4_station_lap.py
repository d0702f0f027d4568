#!/usr/bin/env python3
"""A lap of the paper farm against the real PX4 autopilot (SITL, SIH) with
the ground station attached: `guard fly --laps 1 --serve ADDR`.

PX4 is started as the fault matrix starts it (home on station S1, a UDP
relay between GUARD and PX4's onboard link, a second client on PX4's
ground-station link recording the simulator's truth). While the lap is
flown, this script reads the station as a page would (`/api/state`,
twice a second), opens the page once in headless Chromium for a
screenshot, and at the end checks:

- the lap was flown and the drone docked (GUARD's event log);
- the station's snapshots followed the drone: they moved with it, and
  where they put it agrees with the simulator's truth within a few metres
  (PX4's estimate against SIH's truth);
- the station's timeline holds the lap's events.

  scripts/px4/px4_station_lap.py --rootfs $PX4_SITL_ROOTFS --out out/px4-station
"""
import argparse
import json
import math
import os
import re
import subprocess
import sys
import time
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import px4_fault_matrix as m  # noqa: E402


def get(url):
    with urllib.request.urlopen(url, timeout=5) as r:
        return r.read().decode()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rootfs", default=os.environ.get("PX4_SITL_ROOTFS"))
    ap.add_argument("--guard", default=os.path.join(m.REPO, "target", "release", "guard"))
    ap.add_argument("--out", default=os.path.join(m.REPO, "out", "px4-station"))
    ap.add_argument("--timeout-s", type=float, default=900.0)
    ap.add_argument("--screenshot", help="write the page's screenshot here (PNG)")
    a = ap.parse_args()
    if not a.rootfs:
        sys.exit("--rootfs (or PX4_SITL_ROOTFS) is needed: scripts/px4/px4_sitl_build.sh builds PX4 SITL")
    os.makedirs(a.out, exist_ok=True)
    token = "px4-station-token-0123456789"
    px4 = guard = relay = ground = None
    r = {}
    try:
        px4 = m.start_px4(a.rootfs, a.out, 1.0)
        ground = m.Ground()
        ground.start()
        port = m.free_port()
        relay = m.Relay(port)
        relay.start()
        events = os.path.join(a.out, "events.jsonl")
        cmd = [a.guard, "fly", "--link", f"udpin:127.0.0.1:{port}", "--farm", m.FARM, "--no-signing",
               "--laps", "1", "--window-h", "1", "--connect-timeout-s", "60", "--log", events,
               "--serve", "127.0.0.1:0"]
        gerr = open(os.path.join(a.out, "guard.log"), "w+")
        guard = subprocess.Popen(cmd, stdout=gerr, stderr=subprocess.STDOUT, cwd=m.REPO,
                                 env=dict(os.environ, GUARD_STATION_TOKEN=token))
        url = None
        t0 = time.time()
        while url is None and time.time() - t0 < 30:
            time.sleep(0.3)
            with open(gerr.name) as g:
                found = re.search(r"station: (http://127\.0\.0\.1:\d+/)", g.read())
            url = found.group(1) if found else None
        if url is None:
            raise RuntimeError("guard fly did not start its station")
        m.log(f"station at {url}")
        # The station's frame is the farm's local one; the truth is from
        # PX4's home, the drone's station (where its tour starts).
        home = json.loads(get(url + "api/setup"))["map"]["tours"][0][0]
        samples = []  # (wall, station east/north, truth east/north, status)
        shot = False
        timeline = ""
        deadline = time.time() + a.timeout_s
        while time.time() < deadline and guard.poll() is None:
            time.sleep(0.5)
            try:
                st = json.loads(get(url + "api/state"))["state"]
            except Exception:
                continue
            d = st["drones"][0]
            with ground.lock:
                t = ground.truth
            if t is None:
                continue
            e, n = m.to_local((m.HOME[0], m.HOME[1]), t[0], t[1])
            samples.append((time.time(), d["position_m"][0], d["position_m"][1], e, n, d["mission"]["status"]))
            if len(samples) % 10 == 0:
                try:
                    timeline = get(url + "api/timeline")
                except Exception:
                    pass
            if a.screenshot and not shot and d["mission"]["status"] == "patrolling" and len(samples) > 60:
                shot = True
                screenshot(url, a.screenshot)
        if guard.poll() is None:
            guard.kill()
        m.wait_landed(ground, 60)
        log_text = open(events).read() if os.path.exists(events) else ""
        air = [s for s in samples if s[5] in ("patrolling", "returning", "deterring")]
        offs = [math.hypot(s[1] - home[0] - s[3], s[2] - home[1] - s[4]) for s in air]
        moved = sum(math.hypot(b[1] - a_[1], b[2] - a_[2]) for a_, b in zip(air, air[1:]))
        r = {
            "guard_exit": guard.returncode,
            "lap_complete": '"lap_complete","laps":1' in log_text,
            "docked": '"event":"docked"' in log_text,
            "station_timeline_has_lap": '"lap_complete"' in timeline,
            "station_samples": len(samples),
            "station_airborne_samples": len(air),
            "station_track_m": round(moved, 1),
            "station_vs_truth_median_m": round(sorted(offs)[len(offs) // 2], 2) if offs else None,
            "station_vs_truth_max_m": round(max(offs), 2) if offs else None,
            "screenshot": a.screenshot if shot else None,
        }
        r["pass"] = bool(r["lap_complete"] and r["docked"] and r["station_timeline_has_lap"] and len(air) > 20 and moved > 200
                         and offs and sorted(offs)[len(offs) // 2] < 3.0)
    except Exception as ex:
        r["error"] = str(ex)
        r["pass"] = False
    finally:
        m.shut_down(ground, relay, guard, px4)
    print(json.dumps(r, indent=2))
    with open(os.path.join(a.out, "result.json"), "w") as f:
        json.dump(r, f, indent=2)
    sys.exit(0 if r.get("pass") else 1)


def screenshot(url, path):
    """The page in headless Chromium, once, mid-lap."""
    try:
        from playwright.sync_api import sync_playwright
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path="/usr/bin/chromium", headless=True,
                                  args=["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                                        "--disable-component-update", "--disable-sync", "--no-first-run"])
            page = b.new_page(viewport={"width": 1400, "height": 900})
            page.goto(url)
            page.wait_for_function("window.guardStation && window.guardStation.states > 5", timeout=30000)
            time.sleep(3)
            page.screenshot(path=path)
            b.close()
        m.log(f"screenshot {path}")
    except Exception as e:
        m.log(f"no screenshot: {e}")


if __name__ == "__main__":
    main()
