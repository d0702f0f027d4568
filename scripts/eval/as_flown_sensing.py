"""The twin's sensing table as flown: the shape of detection against range
and light from a render calibration (`guard eval --calibrate`, the card's
flight settings and thresholds), scaled so that its nearest bin is the
card's recall on real photographs at its thresholds (which are taken from
a few metres: the nearest the drone gets), and the false positives per
frame of real empty photographs at those thresholds.

Real photos count only as measurements here (recall and false positives
of the real validation set); nothing is trained or chosen on them.

    .venv/bin/python scripts/eval/as_flown_sensing.py RENDER_TABLE.toml REAL_EVAL.json OUT.toml \
        [--scenario fixtures/scenarios/default.toml]

RENDER_TABLE.toml: `guard eval ... --calibrate --sensing RENDER_TABLE.toml`
on the calibration render; REAL_EVAL.json: `guard eval`'s eval.json on
the real validation set at the same card (its `by_light` rows give the
recall and false positives per empty frame of each light: dusk takes
day's, as the detector reads a dusk frame as colour, and keeps its own
drop against day on the renders). With --scenario, OUT is that scenario
with its `[sensing.table.*]` replaced by the table, comments kept.
"""

import argparse
import json
import sys
import tomllib


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("render_table")
    ap.add_argument("real_eval")
    ap.add_argument("out")
    ap.add_argument("--scenario", help="write this scenario with the table in place of its own")
    a = ap.parse_args()
    with open(a.render_table, "rb") as f:
        table = tomllib.load(f)
    real = json.load(open(a.real_eval))
    by = {r["light"]: r for r in real.get("by_light", [])}
    missing = [l for l in ("day", "night") if l not in by]
    if missing:
        sys.exit(f"{a.real_eval}: no by_light row for {missing}: score the real set with its light annotations")
    lines = [
        "# GUARD twin sensing table AS FLOWN: the range and light curve of",
        f"# {a.render_table} (renders, the card's flight settings and thresholds),",
        "# scaled so its nearest bin is the card's recall on real photographs at",
        f"# its thresholds, with their false positives per empty frame ({a.real_eval}).",
        f"# Real photographs scored with {real.get('model')} (tiling {real.get('tiling') or 'none'}).",
        "# Written by scripts/eval/as_flown_sensing.py; `range_m[i]` is the upper end of bin i.",
        "",
    ]
    tops = {l: max(table[l]["p_detect"]) or 1.0 for l in ("day", "night")}
    rows = []
    for light in ("day", "dusk", "night"):
        row = table[light]
        real_light = "night" if light == "night" else "day"
        r = by[real_light]
        recall = r["recall_at_threshold"]
        fp = r["false_positives_per_empty_image"]
        p = [round(recall * x / tops[real_light], 4) for x in row["p_detect"]]
        rows.append((light, r, recall, fp, row["range_m"], p))
    prefix = "sensing.table." if a.scenario else ""
    for light, r, recall, fp, range_m, p in rows:
        lines += [
            f"[{prefix}{light}]",
            f"# real {r['light']}: recall {recall:.3f}, {fp:.3f} false positives per empty frame",
            "range_m = [" + ", ".join(f"{x:.1f}" for x in range_m) + "]",
            "p_detect = [" + ", ".join(str(x) for x in p) + "]",
            f"false_positives_per_frame = {fp:.4f}",
            "",
        ]
    if a.scenario:
        text = open(a.scenario).read().split("\n")
        out, skip = [], False
        for ln in text:
            if ln.startswith("[sensing.table."):
                skip = True
                continue
            if skip and ln.startswith("["):
                skip = False
            if not skip:
                out.append(ln)
        k = next(i for i, ln in enumerate(out) if ln.strip() == "[sensing]")
        end = next((i for i in range(k + 1, len(out)) if out[i].startswith("[")), len(out))
        out[end:end] = [""] + lines
        lines = out
    with open(a.out, "w") as f:
        f.write("\n".join(lines))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
