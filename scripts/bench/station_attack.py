#!/usr/bin/env python3
"""Attacks a `guard serve` station on loopback the way a hostile client on
the farm's network could, all at once, while an operator with the token
sends commands and watches the live view; prints what the operator got and
the station's memory.

The attacks (from 127.0.0.2, an address of this machine other than the
operator's 127.0.0.1):
  memory   WebSocket viewers each sending a never-finished 60 MiB message
           in 1 MiB fragments;
  sockets  idle TCP sockets that never send a byte, past the file limit;
  slow     live viewers that never read;
  flood    requests without a token, as fast as they go.

The station runs under `prlimit --nofile=1024` (a common default). Every
figure is what this run saw; run it against two binaries to compare them:

  .venv/bin/python scripts/bench/station_attack.py --guard target/release/guard --out out/attack
"""

import argparse
import asyncio
import json
import multiprocessing
import os
import resource
import socket
import struct
import subprocess
import sys
import time

TOKEN = "station-attack-token-0123456789"
ATTACKER = "127.0.0.2"
OPERATOR = "127.0.0.1"


def mem_kib(pid):
    """(VmRSS, VmHWM) of a process, KiB."""
    rss = hwm = 0
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    rss = int(line.split()[1])
                elif line.startswith("VmHWM:"):
                    hwm = int(line.split()[1])
    except OSError:
        pass
    return rss, hwm


async def open_from(host, port, src, limit=5.0):
    return await asyncio.wait_for(
        asyncio.open_connection(host, port, local_addr=(src, 0)), limit
    )


async def ws_handshake(host, port, src):
    r, w = await open_from(host, port, src)
    w.write(
        (
            f"GET /api/live HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
            "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
            "Sec-WebSocket-Version: 13\r\n\r\n"
        ).encode()
    )
    await w.drain()
    head = await asyncio.wait_for(r.readuntil(b"\r\n\r\n"), 5)
    status = int(head.split()[1])
    return r, w, status


def frame_head(opcode, length):
    h = bytes([0x80 | opcode])
    if length < 126:
        h += bytes([0x80 | length])
    elif length < 65536:
        h += bytes([0x80 | 126]) + struct.pack(">H", length)
    else:
        h += bytes([0x80 | 127]) + struct.pack(">Q", length)
    return h + b"\x01\x02\x03\x04"


async def memory_attacker(host, port, stats, stop):
    """Sends a 60 MiB message that never ends, in 1 MiB fragments (each
    under a WebSocket library's usual 16 MiB frame limit, so only a
    message limit stops it); reconnects when closed."""
    frag = 1 << 20
    payload = b"\x00" * frag
    while not stop.is_set():
        try:
            r, w, status = await ws_handshake(host, port, ATTACKER)
            if status != 101:
                stats["memory_refused"] += 1
                w.close()
                await asyncio.sleep(0.2)
                continue
            for k in range(60 - 1):
                if stop.is_set():
                    break
                # FIN clear: the message goes on; the first is binary, the
                # rest continuations.
                head = frame_head(0x2 if k == 0 else 0x0, frag)
                w.write(bytes([head[0] & 0x7F]) + head[1:] + payload)
                await asyncio.wait_for(w.drain(), 5)
                stats["memory_bytes_sent"] += frag
            # Never finished: hold it.
            await stop.wait()
        except (OSError, asyncio.TimeoutError, asyncio.IncompleteReadError):
            stats["memory_closed_by_station"] += 1
            await asyncio.sleep(0.05)


async def idle_sockets(host, port, n, stats, stop):
    """Opens `n` sockets that never send; reopens those the station closes."""
    held = []

    async def one():
        while not stop.is_set():
            try:
                r, w = await open_from(host, port, ATTACKER, limit=3)
                stats["idle_open"] += 1
                held.append(w)
                await r.read()  # returns when the station closes it
                stats["idle_closed_by_station"] += 1
                stats["idle_open"] -= 1
            except (OSError, asyncio.TimeoutError):
                stats["idle_connect_failed"] += 1
                await asyncio.sleep(0.2)

    tasks = [asyncio.create_task(one()) for _ in range(n)]
    await stop.wait()
    for t in tasks:
        t.cancel()
    for w in held:
        w.close()


async def slow_viewers(host, port, n, stats, stop):
    """Live viewers that never read a byte."""
    held = []
    for _ in range(n):
        try:
            r, w, status = await ws_handshake(host, port, ATTACKER)
            if status == 101:
                stats["slow_admitted"] += 1
                held.append(w)
            else:
                stats["slow_refused"] += 1
                w.close()
        except (OSError, asyncio.TimeoutError, asyncio.IncompleteReadError, ValueError):
            stats["slow_failed"] += 1
    await stop.wait()
    for w in held:
        w.close()


async def flood(host, port, stats, stop):
    """Requests without a token, as fast as one connection at a time goes."""
    body = b'{"drone": 1, "request": "return_home", "nonce": "flood-nonce-0001"}'
    req = (
        f"POST /api/command HTTP/1.1\r\nHost: {host}:{port}\r\nAuthorization: Bearer wrong-token-wrong\r\n"
        f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\nConnection: close\r\n\r\n"
    ).encode() + body
    while not stop.is_set():
        try:
            r, w = await open_from(host, port, ATTACKER, limit=3)
            w.write(req)
            await w.drain()
            head = await asyncio.wait_for(r.read(64), 3)
            code = head.split()[1].decode() if len(head.split()) > 1 else "none"
            stats["flood_" + code] = stats.get("flood_" + code, 0) + 1
            w.close()
        except (OSError, asyncio.TimeoutError):
            stats["flood_failed"] += 1
            await asyncio.sleep(0.01)


def operator_command(host, port, k):
    """One tokened command from the operator: (status, seconds)."""
    body = json.dumps({"drone": 1, "request": "pause" if k % 2 == 0 else "resume", "nonce": f"operator-nonce-{k:06d}"}).encode()
    req = (
        f"POST /api/command HTTP/1.1\r\nHost: {host}:{port}\r\nAuthorization: Bearer {TOKEN}\r\n"
        f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\nConnection: close\r\n\r\n"
    ).encode() + body
    t0 = time.monotonic()
    try:
        with socket.create_connection((host, port), timeout=10, source_address=(OPERATOR, 0)) as s:
            s.sendall(req)
            head = s.recv(64)
        return int(head.split()[1]), time.monotonic() - t0
    except (OSError, IndexError, ValueError) as e:
        return f"failed: {type(e).__name__}", time.monotonic() - t0


def operator_live(host, port):
    """Whether the operator's page gets its live view: (status, first message type)."""
    key = "dGhlIHNhbXBsZSBub25jZQ=="
    try:
        with socket.create_connection((host, port), timeout=5, source_address=(OPERATOR, 0)) as s:
            s.sendall((f"GET /api/live HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
                       f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
            f = s.makefile("rb")
            head = b""
            while not head.endswith(b"\r\n\r\n"):
                b = f.read(1)
                if not b:
                    return "closed", None
                head += b
            status = int(head.split()[1])
            if status != 101:
                return status, None
            h = f.read(2)
            n = h[1] & 0x7F
            if n == 126:
                n = struct.unpack(">H", f.read(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", f.read(8))[0]
            return status, json.loads(f.read(n)).get("type")
    except (OSError, ValueError, IndexError) as e:
        return f"failed: {type(e).__name__}", None


def timeline_kinds(host, port):
    """The station's timeline after the attack: night events, refusals
    listed one by one, and refusal summaries."""
    kinds = {}
    try:
        with socket.create_connection((host, port), timeout=10, source_address=(OPERATOR, 0)) as s:
            s.sendall(f"GET /api/timeline HTTP/1.1\r\nHost: {host}:{port}\r\nConnection: close\r\n\r\n".encode())
            data = b""
            while chunk := s.recv(65536):
                data += chunk
        for line in data.split(b"\r\n\r\n", 1)[-1].splitlines():
            try:
                m = json.loads(line)
            except ValueError:
                continue
            outcome = str(m.get("line", {}).get("outcome", ""))
            k = "summary" if "refused_unlisted" in m.get("line", {}) else "refused" if outcome.startswith("refused") else m.get("type")
            kinds[k] = kinds.get(k, 0) + 1
    except OSError:
        pass
    return kinds


def operator(host, port, seconds, pid, out):
    """The operator, in a process of its own: a command every half second,
    the live view every other second, the station's memory sampled."""
    commands, lives, peak = [], [], 0
    t_end = time.monotonic() + seconds
    k = 0
    while time.monotonic() < t_end:
        commands.append(operator_command(host, port, k))
        if k % 4 == 0:
            lives.append(operator_live(host, port))
        peak = max(peak, mem_kib(pid)[0])
        k += 1
        time.sleep(0.5)
    out.put((commands, lives, peak))


async def main_async(a, port, proc):
    host = OPERATOR
    stats = {k: 0 for k in [
        "memory_bytes_sent", "memory_closed_by_station", "memory_refused",
        "idle_open", "idle_closed_by_station", "idle_connect_failed",
        "slow_admitted", "slow_refused", "slow_failed", "flood_failed",
    ]}
    stop = asyncio.Event()
    rss0, _ = mem_kib(proc.pid)
    tasks = [asyncio.create_task(memory_attacker(host, port, stats, stop)) for _ in range(a.memory_clients)]
    tasks.append(asyncio.create_task(idle_sockets(host, port, a.idle_sockets, stats, stop)))
    tasks.append(asyncio.create_task(slow_viewers(host, port, a.slow_viewers, stats, stop)))
    tasks += [asyncio.create_task(flood(host, port, stats, stop)) for _ in range(a.flooders)]
    await asyncio.sleep(a.warmup)
    q = multiprocessing.Queue()
    op = multiprocessing.Process(target=operator, args=(host, port, a.seconds, proc.pid, q))
    op.start()
    while op.is_alive() and q.empty():
        await asyncio.sleep(0.2)
    commands, lives, peak_rss = q.get()
    op.join()
    alive = proc.poll() is None
    rss1, hwm = mem_kib(proc.pid)
    timeline = timeline_kinds(host, port)
    stop.set()
    for t in tasks:
        t.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)
    ok = [s for c, s in commands if c == 202]
    slow = [s for s in ok if s > 1.0]
    return {
        "station_alive": alive,
        "station_exit": proc.poll(),
        "operator_commands": len(commands),
        "operator_accepted": len(ok),
        "operator_statuses": sorted({str(c) for c, _ in commands}),
        "operator_latency_s_median": sorted(ok)[len(ok) // 2] if ok else None,
        "operator_latency_s_max": max(ok) if ok else None,
        "operator_over_1s": len(slow),
        "operator_live_views": len(lives),
        "operator_live_ok": sum(1 for s, t in lives if s == 101 and t == "setup"),
        "timeline_events": timeline.get("event", 0),
        "timeline_refusals": timeline.get("refused", 0),
        "timeline_summaries": timeline.get("summary", 0),
        "rss_kib_start": rss0,
        "rss_kib_end": rss1,
        "rss_kib_peak_sampled": peak_rss,
        "vm_hwm_kib": hwm,
        **stats,
    }


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--guard", required=True)
    p.add_argument("--farm", default="fixtures/farms/guard-paper.geojson")
    p.add_argument("--out", required=True)
    p.add_argument("--label", default="station")
    p.add_argument("--seconds", type=float, default=20)
    p.add_argument("--warmup", type=float, default=3)
    p.add_argument("--memory-clients", type=int, default=4)
    p.add_argument("--idle-sockets", type=int, default=1100)
    p.add_argument("--slow-viewers", type=int, default=200)
    p.add_argument("--flooders", type=int, default=8)
    p.add_argument("--nofile", type=int, default=1024)
    a = p.parse_args()
    os.makedirs(a.out, exist_ok=True)
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))
    with socket.socket() as s:
        s.bind((OPERATOR, 0))
        port = s.getsockname()[1]
    env = dict(os.environ, GUARD_STATION_TOKEN=TOKEN)
    log = open(os.path.join(a.out, f"{a.label}-stderr.txt"), "w")
    proc = subprocess.Popen(
        ["prlimit", f"--nofile={a.nofile}", a.guard, "serve", "--twin", "--farm", a.farm, "--seed", "7",
         "--speed", "30", "--listen", f"{OPERATOR}:{port}", "--no-frames", "--out", os.path.join(a.out, a.label)],
        env=env, stderr=log, stdout=log,
    )
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 30:
            try:
                socket.create_connection((OPERATOR, port), 0.5).close()
                break
            except OSError:
                time.sleep(0.2)
        # prlimit execs guard: the same pid.
        result = asyncio.run(main_async(a, port, proc))
    finally:
        proc.kill()
        proc.wait()
    log_path = os.path.join(a.out, a.label, "commands.jsonl")
    result["commands_jsonl_bytes"] = os.path.getsize(log_path) if os.path.exists(log_path) else None
    result["label"] = a.label
    with open(os.path.join(a.out, f"{a.label}.json"), "w") as f:
        json.dump(result, f, indent=1)
    print(json.dumps(result, indent=1))
    ok = result["station_alive"] and result["operator_accepted"] == result["operator_commands"] and result["operator_commands"] > 0
    print(f"{a.label}: {'operator got through' if ok else 'operator was locked out or the station died'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
