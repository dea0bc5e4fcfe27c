"""Gain tuning: scipy's differential evolution over chosen gains, scored on randomised flights.

The objective (configs/tune.yaml) is the p95 steady-state RMSE of a sweep plus a chattering
weight times the median thrust TV rate plus a penalty per failed flight. Every evaluation flies
the same flights (common random numbers), so the search compares gains, not luck.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import yaml
from scipy.optimize import differential_evolution

from asmc_offboard.config import (
    ControllerConfig,
    Section,
    VehicleParams,
    controller_from_dict,
    read_yaml,
)
from asmc_offboard.errors import ConfigError
from asmc_offboard.sim import sweep as S
from asmc_offboard.sim.scenarios import Scenario


@dataclass(frozen=True)
class TuneParam:
    key: str                      # dotted path into the controller config
    lo: float
    hi: float


@dataclass(frozen=True)
class TuneConfig:
    params: tuple[TuneParam, ...]
    rmse_percentile: float
    chattering_weight: float
    failure_penalty: float
    tie_xy: bool
    source: str


def load_tune_config(path: str | Path, base: dict[str, Any]) -> TuneConfig:
    """The tuning set-up (configs/tune.yaml) at ``path``; every tuned key must be a number of
    ``base``, the controller config (as parsed YAML) the search starts from."""
    path = Path(path)
    root = Section(read_yaml(path), path, "")
    root.reject_unknown({"tune"})
    t = root.section("tune")
    t.reject_unknown({"objective", "tie_xy", "parameters"})
    o = t.section("objective")
    o.reject_unknown({"rmse_percentile", "chattering_weight", "failure_penalty"})
    raw = t.data.get("parameters")
    if not isinstance(raw, list) or not raw:
        raise ConfigError(str(path), "tune.parameters", "must be a non-empty list of {key, bounds}")
    params = []
    for i, item in enumerate(raw):
        sec = Section(item, path, f"tune.parameters[{i}]")
        sec.reject_unknown({"key", "bounds"})
        key = sec.text("key")
        try:
            current = get_key(base, key)
        except KeyError:
            raise ConfigError(str(path), f"tune.parameters[{i}].key",
                              f"'{key}' is not a key of the controller config") from None
        if isinstance(current, bool) or not isinstance(current, (int, float)):
            raise ConfigError(str(path), f"tune.parameters[{i}].key", f"'{key}' is not a number")
        lo, hi = sec.vector("bounds", 2)
        if not lo < hi:
            raise ConfigError(str(path), f"tune.parameters[{i}].bounds", "lo must be below hi")
        params.append(TuneParam(key, lo, hi))
    return TuneConfig(tuple(params), o.number("rmse_percentile", 1.0, 100.0),
                      o.number("chattering_weight", 0.0, 1e3), o.number("failure_penalty", 0.0, 1e6),
                      t.boolean("tie_xy", True), str(path))


def get_key(data: dict, dotted: str) -> Any:
    node = data
    for part in dotted.split("."):
        node = node[part]
    return node


def set_key(data: dict, dotted: str, value: float) -> None:
    parts = dotted.split(".")
    node = data
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = float(value)


def apply(base: dict, tune: TuneConfig, x: np.ndarray) -> dict:
    """A copy of the controller mapping with the gains x set (and y tied to x if asked)."""
    data = copy.deepcopy(base)
    for p, v in zip(tune.params, x):
        set_key(data, p.key, v)
        if tune.tie_xy and p.key.startswith("asmc.channels.x."):
            set_key(data, "asmc.channels.y." + p.key.rsplit(".", 1)[1], v)
    return data


@dataclass(frozen=True)
class Score:
    objective: float
    rmse_p: float
    tv_rate_median_n_s: float
    failure_rate: float
    stats: S.SweepStats


def score(ctrl: ControllerConfig, tune: TuneConfig, flights: S.FlightSet, nominal: VehicleParams,
          scen: Scenario, duration_s: float | None) -> Score:
    summary, _ = S.fly_batch("asmc", flights, ctrl, nominal, scen, duration_s=duration_s)
    f = S.per_flight(summary)
    ok = f["failed"] == 0
    dur = duration_s if duration_s is not None else scen.duration_s
    rmse = float(np.percentile(f["ss_rmse_m"][ok], tune.rmse_percentile)) if ok.any() else 10.0
    tv = float(np.median(f["thrust_tv_n"][ok])) / dur if ok.any() else 0.0
    fail = float(np.mean(~ok))
    j = rmse + tune.chattering_weight * tv + tune.failure_penalty * fail
    return Score(j, rmse, tv, fail, S.statistics(summary))


def optimise(base: dict, tune: TuneConfig, flights: S.FlightSet, nominal: VehicleParams,
             scen: Scenario, budget: int, seed: int, duration_s: float | None = None,
             popsize: int = 5, progress: Callable[[int, float], None] | None = None
             ) -> tuple[np.ndarray, float, int]:
    """Run differential evolution with about `budget` objective evaluations.

    DE evaluates whole generations of popsize × len(params) candidates, so the budget is rounded
    down to whole generations, with one generation (the initial population) at the least.

    Returns (best gains, best objective, evaluations used). Gains that the config validation
    rejects (e.g. Ĉ(0) above Ĉmax) score as failures rather than stopping the search.
    """
    dim = len(tune.params)
    per_gen = popsize * dim
    maxiter = max(0, budget // per_gen - 1)
    count = [0]
    best = [np.inf]

    def objective(x: np.ndarray) -> float:
        count[0] += 1
        try:
            ctrl = controller_from_dict(apply(base, tune, x), "<tuning candidate>")
        except ConfigError:
            return tune.failure_penalty
        j = score(ctrl, tune, flights, nominal, scen, duration_s).objective
        best[0] = min(best[0], j)
        if progress:
            progress(count[0], best[0])
        return j

    x0 = np.array([np.clip(get_key(base, p.key), p.lo, p.hi) for p in tune.params])
    res = differential_evolution(objective, [(p.lo, p.hi) for p in tune.params], maxiter=maxiter,
                                 popsize=popsize, seed=seed, polish=False, tol=0.0, x0=x0,
                                 init="latinhypercube", updating="immediate")
    return res.x, float(res.fun), count[0]


def write_config(data: dict, path: Path, header: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(header + yaml.safe_dump(data, sort_keys=False, width=120))
