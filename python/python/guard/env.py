"""Gymnasium and PettingZoo environments over GUARD's twin.

One episode is a stretch of nights on one farm. At each decision the
mission asks its supervisor for (take off or wait on the pad; at a
waypoint, fly on or go home; a confirmed deer: deter it, ignore it or go
home) the agent sees :data:`guard.FEATURE_NAMES` (what ``Policy`` sees, as
numbers; the last four say which actions the safety rules allow) and
answers with one of :data:`guard.ACTIONS`. The shield in Rust has the last
word: a forbidden answer is replaced by the rules' own and counted in
``info["shield_overrides"]``; no action can break a rule.

The reward is in crop kilograms: minus the damage done, the energy used and
the flight time (at the scenario's ``[reward]`` rates) since the last
decision, plus, at the end, the damage the same nights would have seen
without drones. An episode's return is the damage avoided less energy and
wear. Seeded and deterministic: the same seed gives the same episode.

Nothing here decides for the drone or reads a clock.
"""

from __future__ import annotations

import datetime as _dt
from typing import Any

import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as e:  # pragma: no cover - depends on the install
    raise ImportError(
        "guard.env needs gymnasium: pip install './python[rl]'"
    ) from e

from ._twin import ACTIONS, FEATURE_NAMES, Twin

#: Bounds of each feature (guard_core::mission::policy::mlp::features).
_LOW = np.zeros(len(FEATURE_NAMES), dtype=np.float32)
_HIGH = np.ones(len(FEATURE_NAMES), dtype=np.float32)
_LOW[FEATURE_NAMES.index("energy_margin_hkj")] = -5.0
_HIGH[FEATURE_NAMES.index("energy_margin_hkj")] = 5.0
_HIGH[FEATURE_NAMES.index("track_distance_hm")] = 10.0


def _dates(first: str, last: str) -> list[str]:
    a, b = _dt.date.fromisoformat(first), _dt.date.fromisoformat(last)
    if b < a:
        raise ValueError(f"last evening {last} is before the first {first}")
    return [(a + _dt.timedelta(days=k)).isoformat() for k in range((b - a).days + 1)]


class _Core:
    """What the single- and multi-drone environments share."""

    def __init__(self, farm, scenario, drones, first, last, nights):
        if nights < 1:
            raise ValueError("nights must be at least 1")
        self.twin = Twin(farm, scenario=scenario, drones=drones)
        starts = _dates(first, last)
        if len(starts) < nights:
            raise ValueError(f"{first}..{last} holds fewer than {nights} evenings")
        self.starts = starts[: len(starts) - nights + 1]
        self.nights = nights
        self.episode = None
        self.cost = 0.0
        self.last = None
        self.overrides = 0
        self.decisions = 0

    def start(self, rng: np.random.Generator, options: dict | None):
        """Starts an episode; retries later evenings when one has no decision
        (weather kept the drones down all night)."""
        options = options or {}
        start = options.get("start")
        if start and start not in self.starts:
            raise ValueError(
                f"start {start} is not an evening from {self.starts[0]} to {self.starts[-1]} "
                f"(episodes of {self.nights} nights in the environment's range)"
            )
        i = self.starts.index(start) if start else int(rng.integers(len(self.starts)))
        seed = int(options.get("twin_seed", rng.integers(2**63)))
        for k in range(len(self.starts)):
            s = self.starts[(i + k) % len(self.starts)]
            self.episode = self.twin.episode(s, nights=self.nights, seed=seed)
            first = self.episode.step()
            if not first["done"]:
                # Costs before the first decision fall to the first step,
                # so an episode's rewards add up to its return.
                self.cost = 0.0
                self.overrides = 0
                self.decisions = 1
                self.last = first
                return first, s, seed
        raise RuntimeError("no evening in the range has a decision to make")

    def answer(self, action: int):
        if self.episode is None or self.last is None:
            raise RuntimeError("call reset() first")
        a = int(action)
        if not 0 <= a < len(ACTIONS):
            raise ValueError(f"action {action!r} is not in 0..{len(ACTIONS)} ({', '.join(ACTIONS)})")
        if not self.last["allowed"][a]:
            self.overrides += 1
        out = self.episode.step(a)
        if out["done"]:
            reward = self.cost - out["cost_kg"] + out["damage_kg_without_drone"]
            self.last = None
        else:
            cost = out["cost_kg"]
            reward = self.cost - cost
            self.cost = cost
            self.decisions += 1
            self.last = out
        return out, float(reward)


def _obs(d: dict) -> np.ndarray:
    return np.clip(np.asarray(d["features"], dtype=np.float32), _LOW, _HIGH)


def _info(d: dict, core: _Core) -> dict[str, Any]:
    info: dict[str, Any] = {
        "shield_overrides": core.overrides,
        "decisions": core.decisions,
    }
    if d["done"]:
        info["episode"] = {k: v for k, v in d.items() if k != "done"}
    else:
        info["action_mask"] = np.asarray(d["allowed"], dtype=np.int8)
        info["decision"] = d["decision"]
        info["drone"] = d["drone"]
        info["ledger"] = d["ledger"]
    return info


class GuardEnv(gym.Env):
    """One drone's supervisor over a stretch of nights.

    ``farm`` a GeoJSON map, ``scenario`` a TOML file (None: the defaults),
    episodes of ``nights`` evenings starting between ``first`` and
    ``last``. ``reset(options={"start": "YYYY-MM-DD", "twin_seed": n})``
    pins the evening and the twin's seed.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        farm: str,
        scenario: str | None = None,
        first: str = "2025-05-01",
        last: str = "2025-09-30",
        nights: int = 1,
    ):
        self.core = _Core(farm, scenario, 1, first, last, nights)
        self.observation_space = spaces.Box(_LOW, _HIGH, dtype=np.float32)
        self.action_space = spaces.Discrete(len(ACTIONS))
        self._zero = np.zeros(len(FEATURE_NAMES), dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        first, start, twin_seed = self.core.start(self.np_random, options)
        info = _info(first, self.core)
        info["start"], info["twin_seed"] = start, twin_seed
        return _obs(first), info

    def step(self, action):
        out, reward = self.core.answer(action)
        if out["done"]:
            return self._zero.copy(), reward, True, False, _info(out, self.core)
        return _obs(out), reward, False, False, _info(out, self.core)

    def action_masks(self) -> np.ndarray:
        """The actions the safety rules allow now (for masked learners)."""
        if self.core.last is None:
            return np.ones(len(ACTIONS), dtype=bool)
        return np.asarray(self.core.last["allowed"], dtype=bool)


try:
    from pettingzoo import ParallelEnv
except ImportError:  # pragma: no cover - depends on the install
    ParallelEnv = None


if ParallelEnv is not None:

    class GuardParallelEnv(ParallelEnv):
        """Two (or more) drones, one agent each, sharing the farm's reward.

        The twin asks one drone at a time; at each step every agent gets an
        observation, but only the one with ``info["deciding"]`` True is
        answered: the others' actions are ignored (their observation is the
        one of their latest decision).
        """

        metadata = {"render_modes": [], "name": "guard_parallel_v0"}

        def __init__(
            self,
            farm: str,
            scenario: str | None = None,
            drones: int = 2,
            first: str = "2025-05-01",
            last: str = "2025-09-30",
            nights: int = 1,
        ):
            self.core = _Core(farm, scenario, drones, first, last, nights)
            n = self.core.twin.drones
            self.possible_agents = [f"drone_{k + 1}" for k in range(n)]
            self.agents = []
            self._obs_space = spaces.Box(_LOW, _HIGH, dtype=np.float32)
            self._act_space = spaces.Discrete(len(ACTIONS))
            self._latest = {}
            self._rng = np.random.default_rng()

        def observation_space(self, agent):
            return self._obs_space

        def action_space(self, agent):
            return self._act_space

        def _observe(self, d: dict):
            deciding = self.possible_agents[d["drone"]]
            self._latest[deciding] = _obs(d)
            base = _info(d, self.core)
            obs, infos = {}, {}
            for a in self.agents:
                obs[a] = self._latest.get(a, np.zeros(len(FEATURE_NAMES), dtype=np.float32))
                infos[a] = dict(base, deciding=(a == deciding))
            return obs, infos

        def reset(self, seed=None, options=None):
            if seed is not None:
                self._rng = np.random.default_rng(seed)
            self.agents = list(self.possible_agents)
            self._latest = {}
            first, start, twin_seed = self.core.start(self._rng, options)
            obs, infos = self._observe(first)
            for a in infos:
                infos[a].update(start=start, twin_seed=twin_seed)
            return obs, infos

        def step(self, actions):
            d = self.core.last
            if d is None:
                raise RuntimeError("call reset() first")
            agent = self.possible_agents[d["drone"]]
            if agent not in actions:
                raise ValueError(f"{agent} is deciding and has no action in {sorted(actions)}")
            out, reward = self.core.answer(actions[agent])
            rewards = {a: reward for a in self.agents}
            if out["done"]:
                info = _info(out, self.core)
                obs = {a: self._latest.get(a, np.zeros(len(FEATURE_NAMES), dtype=np.float32)) for a in self.agents}
                infos = {a: dict(info, deciding=False) for a in self.agents}
                terms = {a: True for a in self.agents}
                truncs = {a: False for a in self.agents}
                self.agents = []
                return obs, rewards, terms, truncs, infos
            obs, infos = self._observe(out)
            terms = {a: False for a in self.agents}
            truncs = {a: False for a in self.agents}
            return obs, rewards, terms, truncs, infos
