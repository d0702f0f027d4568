"""Writes a model card (MODEL.json beside MODEL.onnx) from the training
record and `guard eval` reports: the threshold is the F1-optimal one on the
validation report (or the lowest above it within a false-positive budget,
and with --night-threshold one for greyscale infrared frames beside the one
for colour frames); the test reports are quoted as measured.

    python scripts/eval/model_card.py fixtures/models/deer-yolov8n \
        --val out/eval/val/eval.json --test out/eval/heldout/eval.json [--test ...] \
        [--input-size out/eval/input-size/choice.json] [--real out/eval/real/eval.json] \
        [--max-fp-per-empty 0.1 [--night-threshold]]
    python scripts/eval/model_card.py fixtures/models/deer-yolov8n --update \
        [--real out/eval/real/eval.json] [--test out/eval/heldout/eval.json ...]

`--real` quotes the model on the real validation set (scripts/eval/real_dataset.py)
beside the rendered figures. `--update` keeps the card's threshold and
validation as they are and puts the reports given into it: `--real` as its
real validation, the `--test` reports in place of its tests (a held-out set
rendered again by a newer renderer, say).
"""
import argparse
import json
from pathlib import Path

KEEP = ["images", "positives", "map50", "map50_95", "best_f1", "best_threshold", "precision_at_best",
        "recall_at_best", "max_recall", "false_positives_per_image", "background_false_positive_rate",
        "threshold_used", "night_threshold_used", "images_read_as_night", "light_disagreements",
        "recall_by_size", "recall_by_light", "false_positives_per_empty_image", "by_light",
        "mean_inference_ms", "data", "split", "input_px"]


def quoted(report):
    """A `guard eval` report as a card quotes it: the figures, without the
    curves (each light's false-positive curve is for choosing thresholds,
    and the report beside the card keeps it)."""
    out = {k: report[k] for k in KEEP if k in report}
    if "by_light" in out:
        out["by_light"] = [{k: v for k, v in light.items() if not k.endswith("_curve")}
                           for light in out["by_light"]]
    return out


def real_summary(path):
    """The real validation set's report, as the card quotes it."""
    out = quoted(json.loads(Path(path).read_text()))
    out["source"] = "scripts/eval/real_dataset.py (vhshen/cameratrap, reserved images left out; measure only)"
    return out


def at_threshold(reports, threshold, night=None):
    """The tests and the real set are quoted at the card's thresholds: a
    report made at others (the card of the model before it, say) would put
    its recall and false positives beside thresholds they were not
    measured at."""
    for p in reports:
        r = json.loads(Path(p).read_text())
        used, used_night = r.get("threshold_used"), r.get("night_threshold_used")
        if used is None or abs(used - threshold) > 1e-4:
            raise SystemExit(f"model_card: {p} was scored at threshold {used}, not this card's {threshold}: "
                             f"run guard eval again with this card beside the model")
        if (used_night is None) != (night is None) or (night is not None and abs(used_night - night) > 1e-4):
            raise SystemExit(f"model_card: {p} was scored at night threshold {used_night}, not this card's "
                             f"{night}: run guard eval again with this card beside the model")


def lowest_within(curve, floor, budget, what):
    """The lowest confidence at or above `floor` whose false positives per
    image without deer are at most `budget` on `curve` (`floor` itself when
    it already is)."""
    if not curve:
        raise SystemExit(f"model_card: --max-fp-per-empty needs empty frames in {what}")
    fp_at_floor = min((fp for t, fp in curve if t <= floor), default=curve[0][1])
    if fp_at_floor <= budget:
        return floor, False
    ok = [t for t, fp in curve if fp <= budget and t >= floor]
    if not ok:
        raise SystemExit(f"model_card: no threshold keeps {budget} false positives per empty frame in {what}")
    return ok[0], True


def light_curve(val, night, path):
    """The validation report's false-positive curve of its night frames, or
    of its colour ones (every other light: day and dusk, each weighted by
    its frames without deer)."""
    parts = [e for e in val.get("by_light", []) if (e.get("light") == "night") == night
             and e.get("empty_images") and e.get("false_positives_per_empty_image_curve")]
    if not parts:
        what = "night" if night else "day or dusk"
        raise SystemExit(f"model_card: --night-threshold needs {what} frames without deer marked in {path} "
                         f"(by_light, each with its curve: a report of today's guard eval)")
    empty = sum(e["empty_images"] for e in parts)
    curves = [e["false_positives_per_empty_image_curve"] for e in parts]
    return [[points[0][0], sum(e["empty_images"] * p[1] for e, p in zip(parts, points)) / empty]
            for points in zip(*curves)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("model", help="path without extension")
    ap.add_argument("--val", help="the validation report (needed unless --update)")
    ap.add_argument("--real", help="guard eval report on the real validation set")
    ap.add_argument("--update", action="store_true",
                    help="keep the card's threshold and validation; put --real and the --test reports into it")
    ap.add_argument("--test", action="append", default=[])
    ap.add_argument("--input-size", help="choice.json of scripts/train/choose_input_size.sh or choose_on_real.sh")
    ap.add_argument("--max-fp-per-empty", type=float, default=None,
                    help="raise the threshold above best F1 where needed so that the validation set's "
                         "false positives per image without deer are at most this")
    ap.add_argument("--night-threshold", action="store_true",
                    help="with --max-fp-per-empty: hold day and night frames to the budget each on their own, "
                         "with a threshold for colour frames and one for greyscale infrared frames")
    a = ap.parse_args()
    if a.night_threshold and a.max_fp_per_empty is None:
        raise SystemExit("model_card: --night-threshold needs --max-fp-per-empty")
    m = Path(a.model)
    if a.update:
        if not a.real and not a.test:
            raise SystemExit("model_card: --update needs --real or --test")
        for p in [*map(Path, a.test), *([Path(a.real)] if a.real else [])]:
            if not p.is_file():
                raise SystemExit(f"model_card: {p}: no such file")
        card = json.loads(m.with_suffix(".json").read_text())
        at_threshold(a.test + ([a.real] if a.real else []), card["threshold"], card.get("night_threshold"))
        if a.real:
            card["real_validation"] = real_summary(a.real)
        if a.test:
            card["tests"] = [quoted(json.loads(Path(p).read_text())) for p in a.test]
        m.with_suffix(".json").write_text(json.dumps(card, indent=2) + "\n")
        what = " and ".join(w for w, on in [("the real validation set", a.real), ("its tests", a.test)] if on)
        print(f"updated {m.with_suffix('.json')} with {what}")
        return
    if not a.val:
        raise SystemExit("model_card: --val is needed")
    for p in [m.with_suffix(".train.json"), Path(a.val), *map(Path, a.test), *([Path(a.real)] if a.real else [])]:
        if not p.is_file():
            raise SystemExit(f"model_card: {p}: no such file")
    train = json.loads(m.with_suffix(".train.json").read_text())
    val = json.loads(Path(a.val).read_text())
    best = val["best_threshold"]
    threshold, night, source = best, None, "best F1 on the validation report below"
    budget = a.max_fp_per_empty
    if a.night_threshold:
        threshold, _ = lowest_within(light_curve(val, False, a.val), best, budget, f"{a.val}'s colour frames")
        night, _ = lowest_within(light_curve(val, True, a.val), best, budget, f"{a.val}'s night frames")
        night = round(night, 4)
        source = (f"for colour frames, and night_threshold for greyscale infrared ones: the lowest confidence "
                  f"above best F1 ({best:.4f}) with at most {budget} false positives per image without deer "
                  f"in that light on the validation report below")
    elif budget is not None:
        threshold, raised = lowest_within(val.get("false_positives_per_empty_image_curve") or [], best, budget,
                                          a.val)
        if raised:
            source = (f"the lowest confidence above best F1 ({best:.4f}) with at most "
                      f"{budget} false positives per image without deer on the validation report below")
    threshold = round(threshold, 4)
    at_threshold(a.test + ([a.real] if a.real else []), threshold, night)
    card = {
        "threshold": threshold,
        **({"night_threshold": night} if night is not None else {}),
        "threshold_from": source,
        "model": m.with_suffix(".onnx").name,
        "task": "deer detection, one class (0: deer)",
        "input": "RGB, letterboxed to the model's square input, 0..1",
        "training": train,
        "validation": quoted(val),
        "tests": [quoted(json.loads(Path(p).read_text())) for p in a.test],
    }
    if a.real:
        card["real_validation"] = real_summary(a.real)
    if a.input_size:
        card["input_size"] = json.loads(Path(a.input_size).read_text())
    m.with_suffix(".json").write_text(json.dumps(card, indent=2) + "\n")
    print(f"wrote {m.with_suffix('.json')} (threshold {card['threshold']}"
          + (f", night {night})" if night is not None else ")"))


if __name__ == "__main__":
    main()
