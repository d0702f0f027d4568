"""Season sweeps on Ray: ``python -m guard.sweep GRID.toml --out DIR``.

A grid (TOML, paths relative to it) names farms, dock layouts, drone
counts, packs, policies and seeds; every combination is one season of the
twin, run as a Ray task. On one machine it starts a local Ray; with
``RAY_ADDRESS`` set it joins that cluster, unchanged (every node needs the
``guard`` package; the tasks carry the farm, scenario and policy files'
text, so the nodes need no shared disk).

A task whose worker dies is retried (``--retries``, Ray's own task
retries); one that still fails, or raises, is never dropped: its row in
``seasons.csv`` says ``missing`` and why, and ``summary.json`` lists it.
``--sequential`` runs the same seasons one after another in this process
instead (the baseline a sweep's wall time is compared with), and
``--kill-first N`` kills the worker of each of the first N seasons on its
first try (to show the retries).

Outputs in DIR: ``seasons.csv`` (one row a season), ``summary.json`` (the
grid, counts, wall time, missing seasons) and ``damage.svg`` (damage
reduction against pack size, one line a drone count, mean and spread over
seeds).
"""

from __future__ import annotations

import argparse
import copy
import csv
import itertools
import json
import math
import os
import sys
import tempfile
import time
import tomllib
from pathlib import Path

COLUMNS = [
    "job", "farm", "docks", "drones", "pack", "policy", "seed", "status",
    "attempts", "damage_reduction_pct", "damage_kg", "damage_kg_without_drone",
    "energy_kj", "flight_hours", "deterrence_flights", "median_time_to_deter_s",
    "charge_cycles", "violations", "shield_overrides", "policy_decisions",
    "wall_s", "error",
]


class GridError(ValueError):
    """A grid file that cannot be swept; the message names what is wrong."""


def _list(grid: dict, key: str, default):
    v = grid.get(key, default)
    if not isinstance(v, list) or not v:
        raise GridError(f"{key} must be a non-empty list, not {v!r}")
    return v


def _dotted(table: dict, where: str) -> dict:
    """{"mission.pack.capacity_ah": 5} -> {"mission": {"pack": {...}}}."""
    out: dict = {}
    for key, value in table.items():
        parts = key.split(".")
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise GridError(f"{where}: {key} overlaps another key")
        node[parts[-1]] = value
    return out


def _merge(a: dict, b: dict) -> dict:
    out = copy.deepcopy(a)
    for k, v in b.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def _with_docks(farm_text: str, docks, farm: str, name: str) -> str:
    """The farm's GeoJSON with its stations moved to ``docks`` ([lon, lat]
    each, in the map's order)."""
    if not docks:
        return farm_text
    g = json.loads(farm_text)
    stations = [f for f in g.get("features", []) if f.get("properties", {}).get("role") == "station"]
    if len(docks) != len(stations):
        raise GridError(f"docks.{name}: {len(docks)} positions for the {len(stations)} stations of {farm}")
    for f, p in zip(stations, docks):
        if not (isinstance(p, list) and len(p) == 2 and all(isinstance(x, (int, float)) for x in p)):
            raise GridError(f"docks.{name}: {p!r} is not [lon, lat]")
        f["geometry"] = {"type": "Point", "coordinates": [float(p[0]), float(p[1])]}
    return json.dumps(g)


def load_grid(path: Path) -> tuple[dict, list[dict]]:
    """Reads a grid and expands it into jobs (one a season)."""
    try:
        grid = tomllib.loads(path.read_text())
    except OSError as e:
        raise GridError(f"cannot read the grid {path}: {e}") from e
    except tomllib.TOMLDecodeError as e:
        raise GridError(f"grid {path} is not TOML: {e}") from e
    known = {"name", "start", "end", "seeds", "farms", "docks", "drones", "packs", "policies", "scenario"}
    unknown = sorted(set(grid) - known)
    if unknown:
        raise GridError(f"grid {path}: unknown keys {unknown} (known: {sorted(known)})")
    here = path.parent
    start, end = grid.get("start", "2025-04-15"), grid.get("end", "2025-10-31")
    seeds = grid.get("seeds", 10)
    seeds = list(range(seeds)) if isinstance(seeds, int) else seeds
    if not seeds or not all(isinstance(s, int) and s >= 0 for s in seeds):
        raise GridError(f"seeds must be a count or a list of seeds >= 0, not {grid.get('seeds')!r}")
    farms = _list(grid, "farms", None)
    drones = _list(grid, "drones", [1])
    if not all(isinstance(d, int) and d >= 1 for d in drones):
        raise GridError(f"drones must be counts >= 1, not {drones!r}")
    policies = _list(grid, "policies", ["rules"])
    docks = grid.get("docks", {"as drawn": []})
    packs = grid.get("packs", {"default": {}})
    if not isinstance(docks, dict) or not docks:
        raise GridError("docks must be a table of named layouts")
    if not isinstance(packs, dict) or not packs:
        raise GridError("packs must be a table of named packs")
    files: dict[str, str] = {}
    scenario_text = None
    if "scenario" in grid:
        sp = here / grid["scenario"]
        try:
            scenario_text = sp.read_text()
        except OSError as e:
            raise GridError(f"cannot read the scenario {sp}: {e}") from e
        side = tomllib.loads(scenario_text)
        for name in [side.get("weather", {}).get("csv"), side.get("policy", {}).get("file")]:
            if name:
                files[name] = (sp.parent / name).read_text()
    farm_texts = {}
    for f in farms:
        try:
            farm_texts[f] = (here / f).read_text()
        except OSError as e:
            raise GridError(f"cannot read the farm {here / f}: {e}") from e
    policy_files = {}
    for p in policies:
        if p != "rules":
            try:
                policy_files[p] = (here / p).read_text()
            except OSError as e:
                raise GridError(f"cannot read the policy {here / p}: {e}") from e
    jobs = []
    for farm, (dname, dpos), n, (pname, ptable), policy, seed in itertools.product(
        farms, docks.items(), drones, packs.items(), policies, seeds
    ):
        if not isinstance(ptable, dict):
            raise GridError(f"packs.{pname} must be a table of scenario keys")
        over = _dotted(ptable, f"packs.{pname}")
        job_files = dict(files)
        if policy != "rules":
            job_files["policy.json"] = policy_files[policy]
            over = _merge(over, {"policy": {"kind": "learned", "file": "policy.json"}})
        jobs.append({
            "job": len(jobs), "farm": farm, "docks": dname, "drones": n, "pack": pname,
            "policy": policy, "seed": seed, "start": start, "end": end,
            "farm_text": _with_docks(farm_texts[farm], dpos, farm, dname),
            "scenario_text": scenario_text, "files": job_files, "overrides": over,
        })
    return grid, jobs


def run_job(job: dict, marks: str | None = None, kill: bool = False) -> dict:
    """One season, from the job's own copies of its files."""
    import guard

    # Tries are counted in files under ``marks``, where it exists: on this
    # machine; a node of a cluster without that folder leaves them uncounted.
    attempt = ""
    if marks is not None and Path(marks).is_dir():
        mark = Path(marks) / f"{job['job']}"
        with open(mark, "a") as f:
            f.write("x")
        attempt = mark.stat().st_size
        if kill and attempt == 1:
            os._exit(17)  # a worker killed mid-task
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="guard-sweep-") as d:
        d = Path(d)
        (d / "farm.geojson").write_text(job["farm_text"])
        for name, text in job["files"].items():
            (d / name).write_text(text)
        scenario = None
        if job["scenario_text"] is not None:
            (d / "scenario.toml").write_text(job["scenario_text"])
            scenario = str(d / "scenario.toml")
        over = job["overrides"]
        if over and scenario is None and "policy.json" in job["files"]:
            # Without a scenario file, files named in overrides are read
            # from the working folder: name the policy by its full path.
            over = _merge(over, {"policy": {"file": str(d / "policy.json")}})
        s = guard.run_season(
            str(d / "farm.geojson"), job["start"], job["end"], seed=job["seed"],
            drones=job["drones"], scenario=scenario,
            overrides=json.dumps(over) if over else None,
        )["summary"]
    return {
        "status": "ok", "attempts": attempt,
        "damage_reduction_pct": s["damage_reduction_pct"], "damage_kg": s["damage_kg"],
        "damage_kg_without_drone": s["damage_kg_without_drone"], "energy_kj": s["energy_kj"],
        "flight_hours": s["flight_hours"], "deterrence_flights": s["deterrence_flights"],
        "median_time_to_deter_s": s["median_time_to_deter_s"], "charge_cycles": s["charge_cycles"],
        "violations": sum(s["violations"].values()), "shield_overrides": s["shield_overrides"],
        "policy_decisions": s["policy_decisions"], "wall_s": time.perf_counter() - t0, "error": "",
    }


def _row(job: dict, result: dict) -> dict:
    row = {k: job.get(k, "") for k in ["job", "farm", "docks", "drones", "pack", "policy", "seed"]}
    row.update(result)
    return {k: row.get(k, "") for k in COLUMNS}


def run_sequential(jobs: list[dict]) -> list[dict]:
    rows = []
    for job in jobs:
        try:
            rows.append(_row(job, {**run_job(job), "attempts": 1}))
        except Exception as e:  # noqa: BLE001 - recorded, never dropped
            rows.append(_row(job, {"status": "missing", "error": f"{type(e).__name__}: {e}"}))
    return rows


def run_ray(jobs: list[dict], retries: int, kill_first: int, marks: str) -> list[dict]:
    import ray

    if not ray.is_initialized():
        if os.environ.get("RAY_ADDRESS"):
            ray.init(log_to_driver=False)
        else:
            ray.init(include_dashboard=False, log_to_driver=False)
    task = ray.remote(max_retries=retries, retry_exceptions=False)(run_job)
    pending = {task.remote(j, marks, j["job"] < kill_first): j for j in jobs}
    rows = []
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        ref = done[0]
        job = pending.pop(ref)
        try:
            rows.append(_row(job, ray.get(ref)))
        except Exception as e:  # noqa: BLE001 - recorded, never dropped
            # A task's own exception arrives wrapped in Ray's RayTaskError,
            # whose text starts with Ray's "ray::run_job() (pid=..., ip=...)":
            # record the exception the task raised.
            cause = getattr(e, "cause", None)
            if isinstance(cause, BaseException):
                e = cause
            reason = f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"
            rows.append(_row(job, {"status": "missing", "error": reason}))
    rows.sort(key=lambda r: r["job"])
    for r in rows:
        mark = Path(marks) / f"{r['job']}"
        if mark.exists():
            r["attempts"] = mark.stat().st_size
    return rows


def _stats(xs):
    m = sum(xs) / len(xs)
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1)) if len(xs) > 1 else 0.0
    return m, sd


def plot(rows: list[dict], path: Path, title: str) -> None:
    """Damage reduction against pack, one line a drone count (and farm,
    docks and policy when the grid varies them): mean with one standard
    deviation over seeds, and every seed as a dot."""
    ok = [r for r in rows if r["status"] == "ok"]
    packs = list(dict.fromkeys(r["pack"] for r in rows))
    keys = list(dict.fromkeys((r["farm"], r["docks"], r["policy"], r["drones"]) for r in rows))
    vary = [len({k[i] for k in keys}) > 1 for i in range(4)]
    W, H, L, R, T, B = 720, 440, 70, 200, 50, 60
    ys = [float(r["damage_reduction_pct"]) for r in ok] or [0.0, 100.0]
    lo, hi = math.floor(min(ys) / 10) * 10, math.ceil(max(ys) / 10) * 10
    hi = hi if hi > lo else lo + 10
    def X(i):
        return L + (W - L - R) * (i + 0.5) / len(packs)
    def Y(v):
        return T + (H - T - B) * (1 - (v - lo) / (hi - lo))
    colours = ["#1b6ca8", "#d1495b", "#2e933c", "#edae49", "#6a4c93", "#00798c"]
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
           f'<rect width="{W}" height="{H}" fill="white"/>',
           f'<text x="{L}" y="24" font-size="15">{title}</text>']
    for k in range(6):
        v = lo + (hi - lo) * k / 5
        out.append(f'<line x1="{L}" x2="{W - R}" y1="{Y(v):.1f}" y2="{Y(v):.1f}" stroke="#ddd"/>')
        out.append(f'<text x="{L - 8}" y="{Y(v) + 4:.1f}" text-anchor="end">{v:.0f}</text>')
    for i, p in enumerate(packs):
        out.append(f'<text x="{X(i):.1f}" y="{H - B + 20}" text-anchor="middle">{p}</text>')
    out.append(f'<text x="{(L + W - R) / 2:.0f}" y="{H - 15}" text-anchor="middle">pack</text>')
    out.append(f'<text transform="translate(18 {(T + H - B) / 2:.0f}) rotate(-90)" text-anchor="middle">damage reduction, % (mean, 1 sd, seeds)</text>')
    for c, key in enumerate(keys):
        col = colours[c % len(colours)]
        pts = []
        for i, p in enumerate(packs):
            vals = [float(r["damage_reduction_pct"]) for r in ok if (r["farm"], r["docks"], r["policy"], r["drones"]) == key and r["pack"] == p]
            if not vals:
                continue
            m, sd = _stats(vals)
            x = X(i) + (c - (len(keys) - 1) / 2) * 8
            for v in vals:
                out.append(f'<circle cx="{x:.1f}" cy="{Y(v):.1f}" r="1.6" fill="{col}" opacity="0.35"/>')
            out.append(f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{Y(m - sd):.1f}" y2="{Y(m + sd):.1f}" stroke="{col}" stroke-width="2"/>')
            out.append(f'<circle cx="{x:.1f}" cy="{Y(m):.1f}" r="4" fill="{col}"/>')
            pts.append(f"{x:.1f},{Y(m):.1f}")
        if len(pts) > 1:
            out.append(f'<polyline points="{" ".join(pts)}" fill="none" stroke="{col}" stroke-width="1.5"/>')
        label = " ".join(
            s for s, v in zip([Path(key[0]).stem, f"docks {key[1]}", f"policy {Path(key[2]).stem}", f"{key[3]} drone{'s' if key[3] > 1 else ''}"], vary[:3] + [True]) if v
        )
        y = T + 18 * c + 10
        out.append(f'<circle cx="{W - R + 20}" cy="{y - 4}" r="4" fill="{col}"/><text x="{W - R + 30}" y="{y}">{label}</text>')
    missing = sum(1 for r in rows if r["status"] != "ok")
    if missing:
        out.append(f'<text x="{W - R + 20}" y="{H - B}" fill="#b00">{missing} season(s) missing</text>')
    out.append("</svg>")
    path.write_text("\n".join(out) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m guard.sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("grid", type=Path, help="the grid (TOML)")
    ap.add_argument("--out", type=Path, required=True, help="output folder")
    ap.add_argument("--sequential", action="store_true", help="run one after another in this process, no Ray")
    ap.add_argument("--retries", type=int, default=3, help="retries of a season whose worker dies (default 3)")
    ap.add_argument("--kill-first", type=int, default=0, metavar="N", help="kill the worker of each of the first N seasons on its first try")
    ap.add_argument("--limit", type=int, default=0, help="run only the first N seasons of the grid")
    a = ap.parse_args(argv)
    try:
        grid, jobs = load_grid(a.grid)
    except (GridError, OSError) as e:
        print(f"guard.sweep: {e}", file=sys.stderr)
        return 2
    if a.limit:
        jobs = jobs[: a.limit]
    a.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if a.sequential:
        rows = run_sequential(jobs)
        how = "sequential, one process"
    else:
        marks = tempfile.mkdtemp(prefix="guard-sweep-marks-")
        rows = run_ray(jobs, a.retries, a.kill_first, marks)
        how = "ray cluster " + os.environ["RAY_ADDRESS"] if os.environ.get("RAY_ADDRESS") else "local ray"
    wall = time.perf_counter() - t0
    with open(a.out / "seasons.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    missing = [{"job": r["job"], "seed": r["seed"], "error": r["error"]} for r in rows if r["status"] != "ok"]
    summary = {
        "grid": str(a.grid), "name": grid.get("name", a.grid.stem), "how": how,
        "seasons": len(rows), "ok": len(rows) - len(missing), "missing": missing,
        "retried": sum(1 for r in rows if isinstance(r["attempts"], int) and r["attempts"] > 1),
        "wall_s": wall, "cpus": os.cpu_count(),
    }
    (a.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    plot(rows, a.out / "damage.svg", grid.get("name", a.grid.stem))
    print(f"{summary['ok']} of {len(rows)} seasons in {wall:.1f} s ({how}); "
          f"{summary['retried']} retried, {len(missing)} missing; {a.out}/seasons.csv")
    return 0 if not missing else 1


if __name__ == "__main__":
    sys.exit(main())
