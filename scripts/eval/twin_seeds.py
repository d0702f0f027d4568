#!/usr/bin/env python3
"""Seasons of the twin over several seeds and scenarios, side by side:
damage reduction, deterrence flights, deterrence flights at no deer,
confirmed tracks at no deer, deer detected and scared off, flight hours,
violations, as mean +- standard deviation (range).

  python3 scripts/eval/twin_seeds.py --seeds 0-9 \
      fixtures/scenarios/default.toml fixtures/scenarios/as-flown.toml

Writes OUT/seeds.json (every season's summary) and OUT/seeds.md (the
table) and prints the table.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

ROWS = [
    ("damage reduction, %", "damage_reduction_pct", 1),
    ("deterrence flights", "deterrence_flights", 0),
    ("... at no deer (false deterrence)", "false_deterrence_flights", 0),
    ("confirmed tracks at no deer", "false_confirmations", 0),
    ("deer not chased on places learned as clutter", "deer_declined_as_clutter", 0),
    ("deer detected", "deer_detected", 0),
    ("deer scared off", "deer_deterred", 0),
    ("flight hours", "flight_hours", 1),
    ("violations", None, 0),
]


def seeds(text):
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(s) for s in text.split(",")]


def violations(summary):
    return sum(v for v in summary["violations"].values() if isinstance(v, (int, float)))


def cell(xs, digits):
    fmt = f"{{:,.{digits}f}}"
    if len(xs) == 1:
        return fmt.format(xs[0])
    m, sd = statistics.mean(xs), statistics.stdev(xs)
    return f"{fmt.format(m)} ± {fmt.format(sd)} ({fmt.format(min(xs))}-{fmt.format(max(xs))})"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenarios", nargs="+")
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--farm", default=os.path.join(REPO, "fixtures", "farms", "guard-paper.geojson"))
    ap.add_argument("--guard", default=os.path.join(REPO, "target", "release", "guard"))
    ap.add_argument("--out", default=os.path.join(REPO, "out", "twin-seeds"))
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    runs = {}
    for sc in a.scenarios:
        name = os.path.splitext(os.path.basename(sc))[0]
        runs[name] = []
        for s in seeds(a.seeds):
            out = os.path.join(a.out, f"{name}-{s}")
            p = subprocess.run([a.guard, "season", "--farm", a.farm, "--scenario", sc, "--seed", str(s),
                                "--out", out], capture_output=True, text=True)
            if p.returncode != 0:
                sys.exit(f"twin_seeds: {name} seed {s} failed: {p.stderr.strip()[-500:]}")
            with open(os.path.join(out, "summary.json")) as f:
                runs[name].append(json.load(f))
    names = list(runs)
    lines = ["| | " + " | ".join(names) + " |", "| --- |" + " --- |" * len(names)]
    for label, key, digits in ROWS:
        cells = []
        for n in names:
            xs = [violations(r) if key is None else r[key] for r in runs[n]]
            cells.append(cell(xs, digits))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    for n in names:
        c = runs[n][0].get("clutter")
        if c:
            pct = "/".join(f"{100 * x:.1f}" for x in c["chance_day_dusk_night"])
            lines.append(f"\n{n}: {c['pieces']} pieces of clutter (seed {runs[n][0]['seed']}), each taken for "
                         f"a deer in {pct} % of the frames that see it (day/dusk/night); a frame sees "
                         f"{c['view_m2']:,.0f} m² of ground")
    table = "\n".join(lines)
    print(table)
    with open(os.path.join(a.out, "seeds.md"), "w") as f:
        f.write(table + "\n")
    with open(os.path.join(a.out, "seeds.json"), "w") as f:
        json.dump(runs, f, indent=1)


if __name__ == "__main__":
    main()
