#!/usr/bin/env python3
"""Drives `guard serve --twin` in headless Chromium, as an operator would.

Starts the station over a twin night, opens its page in Debian's Chromium
(driven by Playwright), and checks, failing with a sentence when not:

- the page loads every asset from the station itself (no request leaves
  the machine);
- the drone's marker moves on the map;
- a deer detection appears (the camera panel's boxes);
- "Return home" without the token is refused (401), and changes nothing;
- "Return home" with the token is accepted, and the event log says the
  drone returned for the operator and docked;
- the station's content security policy blocks nothing the page does.

With --tls the station serves HTTPS with its self-signed certificate, and
Chromium trusts exactly that certificate's public key (the pin the station
prints); a plain-HTTP request to the same port must be refused.

Writes screenshots into --shots. Exit 0 when every check passed.
"""

import argparse
import json
import os
import re
import subprocess
import sys
import time
import urllib.error
import urllib.request


def fail(msg):
    print(f"station check FAILED: {msg}", file=sys.stderr)
    sys.exit(1)


def chromium():
    for c in ("/usr/bin/chromium", "/usr/bin/chromium-browser"):
        if os.path.exists(c):
            return c
    fail("no Chromium (/usr/bin/chromium): scripts/setup.sh installs Debian's chromium")


def wait_js(page, expr, timeout):
    """Polls a page expression until it is true (Playwright's own
    wait_for_function evaluates strings inside the page, which the
    station's content security policy rightly forbids)."""
    t0 = time.time()
    while time.time() - t0 < timeout / 1000:
        if page.evaluate(expr):
            return
        time.sleep(0.1)
    fail(f"timed out after {timeout / 1000:.0f} s waiting for {expr}")


def events(path):
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--guard", required=True)
    ap.add_argument("--farm", required=True)
    ap.add_argument("--out", required=True, help="the station's --out folder")
    ap.add_argument("--shots", required=True, help="folder for screenshots")
    ap.add_argument("--speed", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=7, help="seed 7: a deer enters three minutes after dusk")
    ap.add_argument("--require-image", action="store_true",
                    help="fail unless the camera panel shows a rendered image")
    ap.add_argument("--tls", action="store_true",
                    help="serve HTTPS (self-signed, kept under --out) and pin its key in Chromium")
    a = ap.parse_args()
    from playwright.sync_api import sync_playwright

    token = "browser-test-token-0123456789"

    def shot(name):
        return name.replace("station-", "station-tls-") if a.tls else name
    os.makedirs(a.shots, exist_ok=True)
    tls = ["--tls", "--tls-dir", os.path.join(a.out, "tls")] if a.tls else []
    server = subprocess.Popen(
        [a.guard, "serve", "--twin", "--farm", a.farm, "--speed", str(a.speed),
         "--seed", str(a.seed), "--listen", "127.0.0.1:0", "--out", a.out] + tls,
        stderr=subprocess.PIPE, text=True, env=dict(os.environ, GUARD_STATION_TOKEN=token))
    try:
        url = None
        pin = None
        t0 = time.time()
        while url is None and time.time() - t0 < 60:
            line = server.stderr.readline()
            if not line:
                fail(f"guard serve ended before it listened (exit {server.poll()})")
            m = re.search(r"public-key pin \(SHA-256, base64\) (\S+)", line)
            if m:
                pin = m.group(1)
            m = re.search(r"station: (https?://127\.0\.0\.1:\d+/)", line)
            if m:
                url = m.group(1)
        if url is None:
            fail("guard serve did not say where it listens within 60 s")
        if a.tls:
            if not url.startswith("https://") or pin is None:
                fail(f"with --tls the station should serve https and print its pin: {url}, pin {pin}")
            plain = url.replace("https://", "http://")
            try:
                urllib.request.urlopen(plain, timeout=10)
                fail("a plain-HTTP request to the TLS port was answered")
            except urllib.error.HTTPError as e:
                said = e.read().decode()
                if e.code != 400 or "HTTPS only" not in said:
                    fail(f"plain HTTP to the TLS port: {e.code} {said!r}")
                print(f"plain HTTP to the TLS port: {e.code}, {said.strip()}")
        # Keep draining its stderr so it never blocks.
        import threading
        log = []
        threading.Thread(target=lambda: log.extend(iter(server.stderr.readline, "")), daemon=True).start()

        with sync_playwright() as p:
            # Playwright gives Chromium a fresh, empty profile of its own.
            browser = p.chromium.launch(
                executable_path=chromium(), headless=True,
                args=["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                      "--disable-background-networking", "--disable-component-update",
                      "--disable-sync"] + ([f"--ignore-certificate-errors-spki-list={pin}"] if a.tls else []))
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            outside = []
            page.on("request", lambda r: None if r.url.startswith(url) or r.url.startswith(url.replace("http", "ws"))
                    else outside.append(r.url))
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("console", lambda m: errors.append(m.text) if "Content Security Policy" in m.text else None)
            page.goto(url)
            if a.tls and not page.evaluate("window.isSecureContext"):
                fail("the page over TLS is not a secure context: the pinned certificate was not trusted")
            wait_js(page, "window.guardStation && window.guardStation.states > 2", timeout=30000)
            if outside:
                fail(f"the page asked for something beyond the station: {outside}")

            def pos():
                return page.evaluate("window.guardStation.drones[1] && window.guardStation.drones[1].position_m")

            def status():
                return page.evaluate("window.guardStation.drones[1] && window.guardStation.drones[1].status")

            # Airborne and moving.
            wait_js(page, "['patrolling', 'deterring'].includes(window.guardStation.drones[1].status)", timeout=60000)
            p0 = pos()
            time.sleep(2.0)
            p1 = pos()
            moved = ((p1[0] - p0[0]) ** 2 + (p1[1] - p0[1]) ** 2) ** 0.5
            if moved < 1.0:
                fail(f"the drone's marker did not move in 2 s: {p0} -> {p1}")
            marker = page.locator("path.drone-1")
            if marker.count() != 1:
                fail("no drone marker on the map")
            print(f"drone marker moved {moved:.1f} m in 2 s of wall time")

            # A deer detection: boxes on the camera panel, a confirmed deer
            # on the timeline, and (where the renderer runs) the image.
            wait_js(page, "window.guardStation.detections > 0 && window.guardStation.confirmed > 0", timeout=90000)
            if a.require_image:
                wait_js(page, "window.guardStation.image", timeout=30000)
            info = page.inner_text("#frame-info")
            print(f"detection: {info}; confirmed deer on the timeline; camera image: {page.evaluate('window.guardStation.image')}")
            page.screenshot(path=os.path.join(a.shots, shot("station-deer.png")))
            # Wait for it to be airborne again if it went home to charge.
            wait_js(page, "['patrolling', 'deterring'].includes(window.guardStation.drones[1].status)", timeout=120000)
            page.screenshot(path=os.path.join(a.shots, shot("station-live.png")))

            # Without the token: refused, nothing changes.
            page.fill("#token", "")
            page.click("#cmd-return_home")
            wait_js(page, "window.guardStation.lastCommand !== null", timeout=10000)
            last = page.evaluate("window.guardStation.lastCommand")
            if last["status"] != 401:
                fail(f"return home without the token was not refused: {last}")
            print(f"without the token: {last['status']} {last['answer'].get('error')}")
            time.sleep(1.0)
            if any(e.get("event") == "returning" and e.get("reason") == "operator" for e in events(os.path.join(a.out, "events.jsonl"))):
                fail("a refused command reached the mission")

            # With the token: accepted, the drone comes back.
            page.fill("#token", token)
            page.click("#cmd-return_home")
            wait_js(page, "window.guardStation.lastCommand.status !== 401", timeout=10000)
            last = page.evaluate("window.guardStation.lastCommand")
            if last["status"] != 202:
                fail(f"return home with the token was not accepted: {last}")
            print(f"with the token: {last['status']} accepted #{last['answer'].get('accepted')}")
            wait_js(page, "window.guardStation.drones[1].returning === 'operator' || window.guardStation.drones[1].status === 'docked'", timeout=30000)
            time.sleep(1.0)
            page.screenshot(path=os.path.join(a.shots, shot("station-returning.png")))
            t0 = time.time()
            docked = False
            while time.time() - t0 < 90 and not docked:
                ev = events(os.path.join(a.out, "events.jsonl"))
                k = next((i for i, e in enumerate(ev) if e.get("event") == "returning" and e.get("reason") == "operator"), None)
                docked = k is not None and any(e.get("event") == "docked" for e in ev[k:])
                time.sleep(0.5)
            if not docked:
                fail("the event log does not show the drone returning for the operator and docking")
            wait_js(page, "window.guardStation.drones[1].status === 'docked'", timeout=30000)
            print("event log: returning (operator), then docked")
            page.screenshot(path=os.path.join(a.shots, shot("station-docked.png")))
            cmd_log = events(os.path.join(a.out, "commands.jsonl"))
            if [c["outcome"].split(" ")[0] for c in cmd_log] != ["refused", "accepted"]:
                fail(f"the command log should hold the refusal and the acceptance: {cmd_log}")
            if errors:
                fail(f"the page raised errors: {errors}")
            if outside:
                fail(f"the page asked for something beyond the station: {outside}")
            browser.close()
        print("station check passed")
    finally:
        server.kill()
        server.wait()


if __name__ == "__main__":
    main()
