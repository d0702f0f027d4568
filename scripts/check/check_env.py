"""Checks GUARD's Gymnasium and PettingZoo environments, run by
tests/python_bindings.rs (and by hand: .venv/bin/python scripts/check/check_env.py).

- Gymnasium's own environment checker passes on GuardEnv;
- the same seed gives the same episode, step for step;
- random actions over many seeded episodes break no safety rule, and the
  overrides the environment counts are the shield's own count in Rust;
- an agent that always answers with the rules' choice gets the same
  episode as the rules flown in Rust (Twin.evaluate);
- PettingZoo's parallel API test passes on two drones;
- bad input raises an error naming what is wrong.

Prints one line a check; exits non-zero on the first failure.
"""

import json
import sys

import numpy as np
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import guard
from guard.env import GuardEnv, GuardParallelEnv

FARM = "fixtures/farms/guard-paper.geojson"


def rules_choice(mask):
    """RulePolicy: deter when allowed at a deer, else continue, else home."""
    c, d, r, _ = (guard.ACTIONS.index(a) for a in ("continue", "deter", "return_to_dock", "wait"))
    return d if mask[d] else c if mask[c] else r


def run(env, seed, choose, options=None):
    obs, info = env.reset(seed=seed, options=options)
    steps, total, trace = 0, 0.0, [obs.tobytes()]
    while True:
        a = choose(obs, info)
        obs, r, term, trunc, info = env.step(a)
        steps += 1
        total += r
        trace.append(obs.tobytes())
        if term or trunc:
            return steps, total, info, trace


def main():
    env = GuardEnv(FARM, nights=2)
    check_env(env, skip_render_check=True)
    print("check_env: passed")

    rng = np.random.default_rng(0)
    a = run(env, 11, lambda o, i: int(rng.integers(4)))
    rng = np.random.default_rng(0)
    b = run(env, 11, lambda o, i: int(rng.integers(4)))
    assert a[0] == b[0] and a[1] == b[1] and a[3] == b[3], "same seed, different episode"
    print(f"deterministic: seed 11 twice, {a[0]} steps, return {a[1]:.3f} kg both times")

    steps = overrides = 0
    for seed in range(20):
        rng = np.random.default_rng(seed)
        n, total, info, _ = run(env, seed, lambda o, i: int(rng.integers(4)))
        ep = info["episode"]
        assert ep["violations"] == 0, f"seed {seed}: {ep['violations']} violations"
        assert info["shield_overrides"] == ep["shield_overrides"], (info["shield_overrides"], ep)
        assert ep["policy_decisions"] == n, (ep["policy_decisions"], n)
        assert abs(total - ep["return_kg"]) < 1e-6 * max(1.0, abs(total)), (total, ep["return_kg"])
        steps += n
        overrides += ep["shield_overrides"]
    print(f"random actions: 20 episodes, {steps} decisions, {overrides} overridden by the shield, 0 violations")

    twin = guard.Twin(FARM)
    for seed, start in [(3, "2025-07-01"), (8, "2025-09-12")]:
        n, total, info, _ = run(env, 0, lambda o, i: rules_choice(i["action_mask"]),
                                options={"start": start, "twin_seed": seed})
        ev = twin.evaluate(start, nights=2, seed=seed)
        assert info["episode"]["ledger"] == ev["ledger"], (info["episode"]["ledger"], ev["ledger"])
        assert abs(total - ev["return_kg"]) < 1e-9 * max(1.0, abs(total)), (total, ev["return_kg"])
        assert info["shield_overrides"] == 0
    print("the rules answered from Python fly as the rules in Rust (same ledger and return)")

    pz = GuardParallelEnv(FARM, drones=2)
    parallel_api_test(pz, num_cycles=3000)
    obs, infos = pz.reset(seed=4)
    deciding = [a for a in pz.agents if infos[a]["deciding"]]
    assert len(deciding) == 1, infos
    print(f"PettingZoo parallel_api_test: passed ({', '.join(pz.possible_agents)})")

    for call, needle in [
        (lambda: env.step(7), "action 7 is not in 0..4"),
        (lambda: GuardEnv("nowhere.geojson"), "cannot read the farm map nowhere.geojson"),
        (lambda: GuardEnv(FARM, first="2025-07-02", last="2025-07-01"), "is before the first"),
        (lambda: guard.Twin(FARM).evaluate("2025-07-01", policy="{}"), "not a GUARD policy file"),
        (lambda: guard.Twin(FARM).evaluate("2025-13-01"), "start"),
        (lambda: guard.run_season(FARM, "2025-07-01", "2025-07-02", overrides=json.dumps({"mission": {"pack": {"capacity_ah": -1.0}}})), "capacity_ah"),
    ]:
        env.reset(seed=0)
        try:
            call()
        except (ValueError, OSError, RuntimeError) as e:
            assert needle in str(e), f"{needle!r} not in {e!r}"
        else:
            raise AssertionError(f"no error for {needle!r}")
    print("bad input: errors name what is wrong")


if __name__ == "__main__":
    try:
        main()
    except AssertionError as e:
        print(f"FAILED: {e}", file=sys.stderr)
        sys.exit(1)
