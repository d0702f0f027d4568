"""Writes a model card (MODEL.json beside MODEL.onnx) from the training
record and `guard eval` reports: the threshold is the F1-optimal one on the
validation report; the test reports are quoted as measured.

    python scripts/model_card.py fixtures/models/deer-yolov8n \
        --val out/eval/val/eval.json --test out/eval/heldout/eval.json [--test ...] \
        [--input-size out/eval/input-size/choice.json] [--real out/eval/real/eval.json]
    python scripts/model_card.py fixtures/models/deer-yolov8n --update --real out/eval/real/eval.json

`--real` quotes the model on the real validation set (scripts/real_dataset.py)
beside the rendered figures; `--update` adds it to the card as it stands.
"""
import argparse
import json
from pathlib import Path

KEEP = ["images", "positives", "map50", "map50_95", "best_f1", "best_threshold", "precision_at_best",
        "recall_at_best", "max_recall", "false_positives_per_image", "background_false_positive_rate",
        "threshold_used", "recall_by_size", "recall_by_light", "false_positives_per_empty_image", "by_light",
        "mean_inference_ms", "data", "split", "input_px"]


def real_summary(path):
    """The real validation set's report, as the card quotes it."""
    r = json.loads(Path(path).read_text())
    out = {k: r[k] for k in KEEP if k in r}
    out["source"] = "scripts/real_dataset.py (vhshen/cameratrap, reserved images left out; measure only)"
    return out


def at_threshold(reports, threshold):
    """The tests and the real set are quoted at the card's threshold: a
    report made at another (the card of the model before it, say) would put
    its recall and false positives beside a threshold they were not
    measured at."""
    for p in reports:
        used = json.loads(Path(p).read_text()).get("threshold_used")
        if used is None or abs(used - threshold) > 1e-4:
            raise SystemExit(f"model_card: {p} was scored at threshold {used}, not this card's {threshold}: "
                             f"run guard eval again with --threshold {threshold}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("model", help="path without extension")
    ap.add_argument("--val", help="the validation report (needed unless --update)")
    ap.add_argument("--real", help="guard eval report on the real validation set")
    ap.add_argument("--update", action="store_true", help="keep the card as it is; add --real to it")
    ap.add_argument("--test", action="append", default=[])
    ap.add_argument("--input-size", help="choice.json of scripts/choose_input_size.sh or choose_on_real.sh")
    ap.add_argument("--max-fp-per-empty", type=float, default=None,
                    help="raise the threshold above best F1 where needed so that the validation set's "
                         "false positives per image without deer are at most this")
    a = ap.parse_args()
    m = Path(a.model)
    if a.update:
        if not a.real:
            raise SystemExit("model_card: --update needs --real")
        card = json.loads(m.with_suffix(".json").read_text())
        at_threshold([a.real], card["threshold"])
        card["real_validation"] = real_summary(a.real)
        m.with_suffix(".json").write_text(json.dumps(card, indent=2) + "\n")
        print(f"updated {m.with_suffix('.json')} with the real validation set")
        return
    if not a.val:
        raise SystemExit("model_card: --val is needed")
    for p in [m.with_suffix(".train.json"), Path(a.val), *map(Path, a.test), *([Path(a.real)] if a.real else [])]:
        if not p.is_file():
            raise SystemExit(f"model_card: {p}: no such file")
    train = json.loads(m.with_suffix(".train.json").read_text())
    val = json.loads(Path(a.val).read_text())
    threshold, source = val["best_threshold"], "best F1 on the validation report below"
    if a.max_fp_per_empty is not None:
        curve = val.get("false_positives_per_empty_image_curve") or []
        if not curve:
            raise SystemExit(f"model_card: --max-fp-per-empty needs empty frames in {a.val}")
        fp_at_best = min((fp for t, fp in curve if t <= threshold), default=curve[0][1])
        if fp_at_best > a.max_fp_per_empty:
            ok = [t for t, fp in curve if fp <= a.max_fp_per_empty and t >= threshold]
            if not ok:
                raise SystemExit(f"model_card: no threshold keeps {a.max_fp_per_empty} false positives per empty frame")
            threshold = ok[0]
            source = (f"the lowest confidence above best F1 ({val['best_threshold']:.4f}) with at most "
                      f"{a.max_fp_per_empty} false positives per image without deer on the validation report below")
    threshold = round(threshold, 4)
    at_threshold(a.test + ([a.real] if a.real else []), threshold)
    card = {
        "threshold": threshold,
        "threshold_from": source,
        "model": m.with_suffix(".onnx").name,
        "task": "deer detection, one class (0: deer)",
        "input": "RGB, letterboxed to the model's square input, 0..1",
        "training": train,
        "validation": {k: val[k] for k in KEEP if k in val},
        "tests": [{k: t[k] for k in KEEP if k in t} for t in (json.loads(Path(p).read_text()) for p in a.test)],
    }
    if a.real:
        card["real_validation"] = real_summary(a.real)
    if a.input_size:
        card["input_size"] = json.loads(Path(a.input_size).read_text())
    m.with_suffix(".json").write_text(json.dumps(card, indent=2) + "\n")
    print(f"wrote {m.with_suffix('.json')} (threshold {card['threshold']})")


if __name__ == "__main__":
    main()
