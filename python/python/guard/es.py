"""A learned supervisor: evolution strategies over a small network, and its
comparison with the rules. ``python -m guard.es train|compare``.

The policy is a multilayer perceptron over :data:`guard.FEATURE_NAMES`
(22 inputs, 16 tanh units, one output an action), written as GUARD's
``guard-policy-mlp/1`` JSON, which the Rust side runs
(``[policy] kind = "learned"``). It is trained by natural evolution
strategies (Salimans et al. 2017: antithetic Gaussian perturbations,
rank-shaped returns, Adam) on whole episodes of nights flown in the twin,
each population scored on the same episodes. The network starts as the
rules, so whatever it learns is measured against them. Evaluation runs in
Rust with the GIL released, so threads run episodes side by side.

The episode's return is the environment's (``guard.env``): crop damage
avoided less energy and flight wear, in crop kilograms. Training uses
seeds from ``--seed-base`` (1,000,000 by default) and the farm given;
``compare`` uses seeds 0.. and any farm, none of which training saw.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import datetime as dt
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from ._twin import ACTIONS, FEATURE_NAMES, Twin

HIDDEN = 24
#: Thresholds of the step units the network starts with: the time of
#: night and the charge, where a supervisor's choices plausibly turn.
NIGHT_STEPS = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
CHARGE_STEPS = [0.3, 0.45, 0.6, 0.75, 0.9]
N_IN = len(FEATURE_NAMES)
N_OUT = len(ACTIONS)


def _shapes():
    return [(HIDDEN, N_IN), (HIDDEN,), (N_OUT, HIDDEN), (N_OUT,)]


def size() -> int:
    return sum(int(np.prod(s)) for s in _shapes())


def unpack(theta: np.ndarray):
    out, k = [], 0
    for s in _shapes():
        n = int(np.prod(s))
        out.append(theta[k : k + n].reshape(s))
        k += n
    return out


def rules_start(rng: np.random.Generator, scale: float = 1.0) -> np.ndarray:
    """Weights whose choices are the rules': hidden units 0-3 carry the
    allowed flags, unit 4 whether a deer is on offer; the outputs prefer
    deter, then continue, then going home. Units 5-18 are steps in the
    time of night and in the charge, which nothing listens to yet: a band
    of the night in which to wait or go home is then two output weights
    away, not a coincidence of many. The last units start small."""
    w1 = rng.normal(0.0, 0.05, (HIDDEN, N_IN))
    b1 = np.zeros(HIDDEN)
    k = 5
    for name, steps in (("night_fraction", NIGHT_STEPS), ("battery_soc", CHARGE_STEPS)):
        for c in steps:
            w1[k] = 0.0
            w1[k, FEATURE_NAMES.index(name)] = 20.0
            b1[k] = -20.0 * c
            k += 1
    w2 = np.zeros((N_OUT, HIDDEN))
    b2 = np.zeros(N_OUT)
    allowed0 = FEATURE_NAMES.index("allowed_continue")
    for k in range(4):
        w1[k] = 0.0
        w1[k, allowed0 + k] = 3.0
    w1[4] = 0.0
    w1[4, FEATURE_NAMES.index("decision_deer")] = 3.0
    c, d, r, w = (ACTIONS.index(a) for a in ("continue", "deter", "return_to_dock", "wait"))
    # ``scale`` sets the margins between the choices: smaller margins let
    # the search's perturbations flip decisions more often.
    w2[c, 0], w2[d, 1], w2[r, 2], w2[w, 3] = scale * 1.0, scale * 2.0, scale * 0.5, scale * 0.5
    return np.concatenate([a.ravel() for a in (w1, b1, w2, b2)])


def centred_ranks(r: np.ndarray) -> np.ndarray:
    """Returns as centred ranks in [-0.5, 0.5], equal returns sharing
    their mean rank (so a tie pushes nowhere)."""
    order = np.argsort(r, kind="stable")
    ranks = np.empty(len(r))
    i = 0
    while i < len(r):
        j = i
        while j + 1 < len(r) and r[order[j + 1]] == r[order[i]]:
            j += 1
        ranks[order[i : j + 1]] = (i + j) / 2
        i = j + 1
    return ranks / max(len(r) - 1, 1) - 0.5


def to_json(theta: np.ndarray, trained: dict | None = None) -> str:
    w1, b1, w2, b2 = unpack(theta)
    return json.dumps({
        "format": "guard-policy-mlp/1",
        "features": list(FEATURE_NAMES),
        "actions": list(ACTIONS),
        "activation": "tanh",
        "layers": [
            {"weights": w1.tolist(), "bias": b1.tolist()},
            {"weights": w2.tolist(), "bias": b2.tolist()},
        ],
        "trained": trained or {},
    })


def _starts(first: str, last: str, nights: int) -> list[str]:
    a, b = dt.date.fromisoformat(first), dt.date.fromisoformat(last)
    n = (b - a).days + 1 - nights + 1
    if n < 1:
        raise ValueError(f"{first}..{last} holds fewer than {nights} evenings")
    return [(a + dt.timedelta(days=k)).isoformat() for k in range(n)]


def train(a) -> int:
    rng = np.random.default_rng(a.seed)
    twin = Twin(a.farm, scenario=a.scenario)
    starts = _starts(a.first, a.last, a.nights)
    theta = rules_start(rng, a.init_scale)
    # Which weights the search moves: all, or the output layer only (the
    # hidden units then stay the rules' flags, the steps and small random
    # features: fewer dimensions, a search that finds more in few episodes).
    free = np.ones(theta.size, dtype=bool)
    if a.readout_only:
        free[: HIDDEN * N_IN + HIDDEN] = False
    m, v = np.zeros(free.sum()), np.zeros(free.sum())
    pool = cf.ThreadPoolExecutor(max_workers=a.threads)
    history = []
    t0 = time.perf_counter()

    def objective(result: dict) -> float:
        # The return, less a price on every choice the shield had to
        # replace (a policy that leans on the shield says little).
        return result["return_kg"] - a.override_penalty_kg * result["shield_overrides"]

    def score(th: np.ndarray, episodes) -> float:
        js = to_json(th)
        futs = [pool.submit(twin.evaluate, s, a.nights, seed, js) for s, seed in episodes]
        return float(np.mean([f.result()["return_kg"] for f in futs]))

    def rules_score(episodes) -> float:
        futs = [pool.submit(twin.evaluate, s, a.nights, seed, None) for s, seed in episodes]
        return float(np.mean([f.result()["return_kg"] for f in futs]))

    for gen in range(a.generations):
        episodes = [
            (starts[int(rng.integers(len(starts)))], a.seed_base + int(rng.integers(1_000_000)))
            for _ in range(a.episodes)
        ]
        eps = rng.normal(size=(a.population // 2, int(free.sum())))

        def moved(step):
            th = theta.copy()
            th[free] += step
            return th

        members = [moved(sign * a.sigma * e) for e in eps for sign in (1.0, -1.0)]
        # Every (member, episode) pair at once, so the threads stay busy.
        futs = [
            [pool.submit(twin.evaluate, s, a.nights, seed, to_json(th)) for s, seed in episodes]
            for th in members
        ]
        r = np.array([np.mean([objective(f.result()) for f in fs]) for fs in futs])
        shaped = centred_ranks(r)
        grad = np.zeros(int(free.sum()))
        for k, e in enumerate(eps):
            grad += (shaped[2 * k] - shaped[2 * k + 1]) * e
        grad /= len(eps) * a.sigma
        grad -= a.l2 * theta[free]
        # Adam, ascending.
        t = gen + 1
        m = 0.9 * m + 0.1 * grad
        v = 0.999 * v + 0.001 * grad**2
        theta = moved(a.lr * (m / (1 - 0.9**t)) / (np.sqrt(v / (1 - 0.999**t)) + 1e-8))
        row = {"generation": gen, "mean_return_kg": float(r.mean()), "best_return_kg": float(r.max()),
               "elapsed_s": time.perf_counter() - t0}
        if gen % a.check_every == 0 or gen == a.generations - 1:
            row["current_return_kg"] = score(theta, episodes)
            row["rules_return_kg"] = rules_score(episodes)
        history.append(row)
        print(json.dumps(row), flush=True)
    trained = {
        "method": "natural evolution strategies (antithetic, rank-shaped, Adam), started from the rules",
        "farm": Path(a.farm).name, "scenario": a.scenario, "nights_per_episode": a.nights,
        "evenings": [a.first, a.last], "seeds_from": a.seed_base, "generations": a.generations,
        "population": a.population, "episodes_per_generation": a.episodes, "sigma": a.sigma,
        "init_scale": a.init_scale, "readout_only": a.readout_only,
        "override_penalty_kg": a.override_penalty_kg,
        "lr": a.lr, "rng_seed": a.seed, "wall_s": time.perf_counter() - t0,
        "command": "python -m guard.es train " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else "python -m guard.es train",
    }
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(to_json(theta, trained) + "\n")
    Path(a.out).with_suffix(".history.jsonl").write_text("".join(json.dumps(h) + "\n" for h in history))
    print(f"wrote {a.out} after {a.generations} generations in {time.perf_counter() - t0:.0f} s")
    return 0


def _season(twin: Twin, first: str, last: str, seed: int, policy: str | None) -> dict:
    nights = (dt.date.fromisoformat(last) - dt.date.fromisoformat(first)).days + 1
    return twin.evaluate(first, nights, seed, policy)


def compare(a) -> int:
    policy = Path(a.policy).read_text()
    seeds = list(range(a.seeds))
    pool = cf.ThreadPoolExecutor(max_workers=a.threads)
    rows, paired = [], []
    for farm in a.farms:
        twin = Twin(farm, scenario=a.scenario)
        returns = {}
        for name, p in (("rules", None), ("learned", policy)):
            futs = [pool.submit(_season, twin, a.first, a.last, s, p) for s in seeds]
            res = [f.result() for f in futs]
            returns[name] = np.array([x["return_kg"] for x in res])
            def col(f):
                xs = np.array([f(x) for x in res], dtype=float)
                return float(xs.mean()), float(xs.std(ddof=1)) if len(xs) > 1 else 0.0
            tdt = [x["median_time_to_deter_s"] for x in res if x["median_time_to_deter_s"] is not None]
            rows.append({
                "farm": Path(farm).stem, "policy": name, "seasons": len(res),
                "return_kg": col(lambda x: x["return_kg"]),
                "damage_reduction_pct": col(lambda x: x["damage_reduction_pct"]),
                "energy_mj": col(lambda x: x["ledger"]["energy_kj"] / 1000.0),
                "flight_h": col(lambda x: x["ledger"]["flight_s"] / 3600.0),
                "median_time_to_deter_s": (float(np.mean(tdt)), float(np.std(tdt, ddof=1)) if len(tdt) > 1 else 0.0) if tdt else None,
                "shield_overrides": col(lambda x: x["shield_overrides"]),
                "policy_decisions": col(lambda x: x["policy_decisions"]),
                "violations": int(sum(x["violations"] for x in res)),
            })
        d = returns["learned"] - returns["rules"]
        paired.append({
            "farm": Path(farm).stem, "learned_minus_rules_kg": (float(d.mean()), float(d.std(ddof=1)) if len(d) > 1 else 0.0),
            "seeds_learned_better": int((d > 0).sum()), "seeds": len(d),
        })
    def fmt(c, k=1):
        return "-" if c is None else f"{c[0]:.{k}f} ± {c[1]:.{k}f}"
    lines = ["| farm | policy | seasons | return, kg | damage reduction, % | energy, MJ | flight, h | time to deter, s | shield overrides | violations |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['farm']} | {r['policy']} | {r['seasons']} | {fmt(r['return_kg'])} | {fmt(r['damage_reduction_pct'])} | "
                     f"{fmt(r['energy_mj'], 0)} | {fmt(r['flight_h'], 0)} | {fmt(r['median_time_to_deter_s'], 0)} | "
                     f"{fmt(r['shield_overrides'], 0)} | {r['violations']} |")
    lines += ["", "| farm | return, learned minus rules, kg (same seeds) | seeds where the learned policy earns more |", "| --- | --- | --- |"]
    for p in paired:
        lines.append(f"| {p['farm']} | {fmt(p['learned_minus_rules_kg'])} | {p['seeds_learned_better']} of {p['seeds']} |")
    table = "\n".join(lines)
    print(table)
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(json.dumps({"rows": rows, "paired": paired, "seeds": seeds, "evenings": [a.first, a.last],
                                           "policy": a.policy, "scenario": a.scenario}, indent=2) + "\n")
        Path(a.out).with_suffix(".md").write_text(table + "\n")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m guard.es", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="train a policy")
    t.add_argument("--farm", default="fixtures/farms/guard-paper.geojson")
    t.add_argument("--scenario", default=None)
    t.add_argument("--out", default="out/policy/supervisor.json")
    t.add_argument("--first", default="2025-04-15")
    t.add_argument("--last", default="2025-10-31")
    t.add_argument("--nights", type=int, default=7, help="evenings an episode")
    t.add_argument("--generations", type=int, default=40)
    t.add_argument("--population", type=int, default=16, help="even")
    t.add_argument("--episodes", type=int, default=6, help="episodes each member is scored on")
    t.add_argument("--sigma", type=float, default=0.1)
    t.add_argument("--init-scale", type=float, default=1.0, help="margins of the rules the network starts as")
    t.add_argument("--readout-only", action="store_true", help="search the output layer only")
    t.add_argument("--override-penalty-kg", type=float, default=0.0, help="price, in the search's objective, of each choice the shield replaces")
    t.add_argument("--lr", type=float, default=0.03)
    t.add_argument("--l2", type=float, default=0.0, help="weight decay")
    t.add_argument("--seed", type=int, default=0, help="the search's own random seed")
    t.add_argument("--seed-base", type=int, default=1_000_000, help="first twin seed of training")
    t.add_argument("--check-every", type=int, default=5)
    t.add_argument("--threads", type=int, default=os.cpu_count() or 2)
    c = sub.add_parser("compare", help="the policy against the rules on held-out seeds")
    c.add_argument("--policy", required=True)
    c.add_argument("--farms", nargs="+", default=["fixtures/farms/guard-paper.geojson", "fixtures/farms/creek-bend.geojson"])
    c.add_argument("--scenario", default=None)
    c.add_argument("--first", default="2025-04-15")
    c.add_argument("--last", default="2025-10-31")
    c.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1 (training uses 1,000,000 and up)")
    c.add_argument("--threads", type=int, default=os.cpu_count() or 2)
    c.add_argument("--out", default=None, help="JSON (and .md) of the table")
    a = ap.parse_args(argv)
    if a.cmd == "train":
        if a.population < 2 or a.population % 2:
            print("guard.es: --population must be even and at least 2", file=sys.stderr)
            return 2
        return train(a)
    return compare(a)


if __name__ == "__main__":
    sys.exit(main())
