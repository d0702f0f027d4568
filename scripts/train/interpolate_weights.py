"""Mixes two checkpoints of one detector weight by weight (WiSE-FT:
Wortsman et al. 2022, "Robust fine-tuning of zero-shot models"): for each
ALPHA, every float tensor becomes (1 - ALPHA) * ZERO_SHOT + ALPHA *
FINE_TUNED, batch-norm statistics included.

GUARD's use: ZERO_SHOT is the low model whose backbone and neck are still
COCO's (it sees real deer, few small rendered ones), FINE_TUNED the same
network trained further on renders with every layer free (it sees rendered
deer from above, and fewer real ones). A mix in between can keep much of
the first's transfer to real photographs and much of the second's fit to
renders; each ALPHA is then measured (scripts/train/choose_on_real.sh), never
assumed. FINE_TUNED must be trained from ZERO_SHOT for the mix to mean
anything: both must share one architecture, tensor for tensor.

    .venv-train/bin/python scripts/train/interpolate_weights.py ZERO_SHOT.pt FINE_TUNED.pt \
        --alpha 0.25 0.5 0.75 --out out/models/wise

writes out/models/wise-a0.25.pt and so on. `--backbone-alpha B` mixes the
backbone (the layers the architecture's yaml lists under `backbone`, where
the COCO features that see real photographs live) at B and the rest (neck
and detection head) at ALPHA, writing PREFIX-aALPHA-bB.pt for every pair.
Each checkpoint records both parents and its ALPHA
(scripts/train/train_detector.py carries that record into the exported model's
training record). It never trains anything and never reads an image.
"""

import argparse
import sys
from copy import deepcopy
from pathlib import Path


def fail(msg: str) -> None:
    print(f"interpolate_weights: {msg}", file=sys.stderr)
    sys.exit(2)


def network(ck: dict, path: Path):
    """The network an Ultralytics checkpoint holds (its EMA when it has one,
    as Ultralytics itself loads it)."""
    net = ck.get("ema") or ck.get("model")
    if net is None:
        fail(f"{path}: holds no network (neither 'ema' nor 'model')")
    return net.float()


def layer_index(key: str) -> int:
    """The layer a state-dict key belongs to: Ultralytics names them
    `model.N.…`."""
    parts = key.split(".")
    if len(parts) < 2 or parts[0] != "model" or not parts[1].isdigit():
        fail(f"tensor {key}: not an Ultralytics layer name (model.N.…)")
    return int(parts[1])


def backbone_length(net, path: Path) -> int:
    """How many layers the architecture calls its backbone."""
    yaml = getattr(net, "yaml", None) or {}
    if not yaml.get("backbone"):
        fail(f"{path}: its architecture names no backbone, so --backbone-alpha has nothing to mix")
    return len(yaml["backbone"])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("zero_shot", type=Path, help="checkpoint at ALPHA 0")
    ap.add_argument("fine_tuned", type=Path, help="checkpoint at ALPHA 1, trained on from ZERO_SHOT")
    ap.add_argument("--alpha", type=float, nargs="+", required=True, help="mixes to write, each in [0, 1]")
    ap.add_argument(
        "--backbone-alpha",
        type=float,
        nargs="+",
        help="mix the backbone at each of these instead (neck and head at --alpha): writes PREFIX-aALPHA-bB.pt",
    )
    ap.add_argument("--out", type=Path, required=True, help="output prefix: writes PREFIX-aALPHA.pt")
    a = ap.parse_args()
    for flag, xs in (("--alpha", a.alpha), ("--backbone-alpha", a.backbone_alpha or [])):
        for x in xs:
            if not 0.0 <= x <= 1.0:
                fail(f"{flag} {x}: must be within 0 and 1")
    for p in (a.zero_shot, a.fine_tuned):
        if not p.is_file():
            fail(f"{p}: no such checkpoint")

    import torch

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from train_detector import checkpoint_record  # noqa: E402

    ck0 = torch.load(a.zero_shot, map_location="cpu", weights_only=False)
    ck1 = torch.load(a.fine_tuned, map_location="cpu", weights_only=False)
    s0 = network(ck0, a.zero_shot).state_dict()
    net1 = network(ck1, a.fine_tuned)
    s1 = net1.state_dict()
    if s0.keys() != s1.keys():
        only = sorted(set(s0) ^ set(s1))
        fail(f"the two networks differ in {len(only)} tensors (e.g. {only[:3]}): not one architecture")
    for k in s0:
        if s0[k].shape != s1[k].shape:
            fail(f"tensor {k}: {tuple(s0[k].shape)} in {a.zero_shot}, {tuple(s1[k].shape)} in {a.fine_tuned}")
    backbone_layers = backbone_length(net1, a.fine_tuned) if a.backbone_alpha else 0
    rec0, rec1 = checkpoint_record(a.zero_shot), checkpoint_record(a.fine_tuned)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    pairs = [(x, b) for x in a.alpha for b in (a.backbone_alpha or [None])]
    for alpha, b in pairs:

        def share(k: str) -> float:
            return b if b is not None and layer_index(k) < backbone_layers else alpha

        mixed = {
            k: ((1 - share(k)) * s0[k] + share(k) * s1[k]) if s0[k].is_floating_point() else s1[k] for k in s0
        }
        net = deepcopy(net1)
        net.load_state_dict(mixed)
        args = dict(ck1.get("train_args") or {})
        both = f"a={alpha:g}" + ("" if b is None else f", backbone a={b:g}")
        args["name"] = f"WiSE-FT {both} of {a.zero_shot.name} and {a.fine_tuned.name}"
        args["pretrained"] = None  # the record below says where it came from
        out = Path(f"{a.out}-a{alpha:g}" + ("" if b is None else f"-b{b:g}") + ".pt")
        torch.save(
            {
                "model": net.half(),
                "epoch": -1,
                "optimizer": None,
                "best_fitness": None,
                "train_args": args,
                "interpolated_from": {
                    "method": "WiSE-FT (Wortsman et al. 2022): (1 - alpha) * zero_shot + alpha * fine_tuned",
                    "alpha": alpha,
                    **({} if b is None else {"backbone_alpha": b, "backbone_layers": backbone_layers}),
                    "zero_shot": rec0,
                    "fine_tuned": rec1,
                },
            },
            out,
        )
        print(f"wrote {out} ({both})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
