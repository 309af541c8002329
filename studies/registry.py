"""The studies a sweep can run: each a callable ``run(params: dict) -> dict of scalars`` with known parameters.

=========  ===========================================================================
name       one task
=========  ===========================================================================
compare    a synthetic motion vs its time-stretched, noisy copy: warped, DTW, Euclidean
ex24       Example 2.4's oscillator with one b-spline warp of ``K`` samples
puppet     ``studies.puppet.run(PuppetConfig(**params))`` (imported only when asked for)
probe      diagnostic: sleeps ``seconds``, returns ``value**2``; ``fail`` raises, ``crash`` kills its worker
=========  ===========================================================================

``get_study(name)`` returns a :class:`Study`; ``Study.check(params)`` rejects unknown
parameter names before any task runs.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
import time
from dataclasses import dataclass
from typing import Callable, Dict

import numpy as np

from workbench.errors import InputError, StudyError

__all__ = ["Study", "STUDIES", "get_study", "register_study"]


@dataclass(frozen=True)
class Study:
    """A sweepable study: ``run(params) -> {name: scalar}``; ``parameters`` maps every accepted name to its default."""

    name: str
    run: Callable[[dict], dict]
    parameters: Dict[str, object]
    description: str = ""

    def check(self, params: dict) -> dict:
        unknown = sorted(set(params) - set(self.parameters))
        if unknown:
            raise InputError(f"study {self.name!r} has no parameter(s) {unknown}; "
                             f"its parameters are {sorted(self.parameters)}")
        return {**self.parameters, **params}


# ------------------------------------------------------------------ compare
COMPARE_DEFAULTS = {"samples": 60, "stretch": 1.4, "noise": 0.02, "seed": 0, "R_v": 1e-2, "num_knots": 30,
                    "max_iterations": 150, "tolerance": 1e-3, "affine": False}


def run_compare(params: dict) -> dict:
    """``a(t) = sin 2 pi t + 0.5 sin 6 pi t`` on [0, 1] s; ``b = a(t^stretch) + noise`` (seeded)."""
    from workbench.compare import dtw_distance, euclidean_distance, warped_distance

    p = {**COMPARE_DEFAULTS, **params}
    if not p["stretch"] > 0:
        raise InputError(f"compare: stretch must be > 0, got {p['stretch']}")
    t = np.linspace(0.0, 1.0, int(p["samples"]))

    def a_of(s):
        return np.sin(2 * math.pi * s) + 0.5 * np.sin(6 * math.pi * s)

    rng = np.random.default_rng(int(p["seed"]))
    a = a_of(t)
    b = a_of(t ** float(p["stretch"])) + float(p["noise"]) * rng.standard_normal(t.size)
    warped = warped_distance(a, b, R_v=float(p["R_v"]), affine=bool(p["affine"]), num_knots=int(p["num_knots"]),
                             max_iterations=int(p["max_iterations"]), tolerance=float(p["tolerance"]))
    return {"warped": warped.value, "warped_exact": warped.exact, "warped_success": warped.success,
            "warped_seconds": warped.seconds, "dtw": dtw_distance(a, b).value,
            "euclidean": euclidean_distance(a, b).value}


# ------------------------------------------------------------------ ex24
def _ex24_defaults() -> dict:
    from studies.ex24 import Ex24Config

    defaults = {f.name: getattr(Ex24Config.quick(), f.name) for f in dataclasses.fields(Ex24Config) if f.name != "Ks"}
    defaults["K"] = 8
    return defaults


def run_ex24(params: dict) -> dict:
    """One b-spline-warp solve of Example 2.4 (``studies.ex24.make_problem``) with ``K`` samples."""
    from studies.ex24 import Ex24Config, make_problem
    from workbench.time_warps import BSplineWarp
    from workbench.transcription import Transcription

    p = dict(params)
    K = int(p.pop("K"))
    config = Ex24Config(**p)
    solution = Transcription(make_problem(config, BSplineWarp(K))).solve(
        solver=config.solver, tolerance=config.tolerance, max_iterations=config.max_iterations, record_history=False)
    return {"cost": solution.cost, "success": solution.success, "iterations": solution.iterations,
            "solve_seconds": solution.solve_seconds, "v_min": float(solution.v.min()), "v_max": float(solution.v.max())}


# ------------------------------------------------------------------ puppet
def _import_puppet():
    try:
        from studies.puppet import PuppetConfig, run
    except Exception as error:  # noqa: BLE001 - a missing or broken study is reported when asked for
        raise StudyError(f"the puppet study cannot be imported ({type(error).__name__}: {error}); "
                         "it is needed only for specs with 'study: puppet'") from error
    return PuppetConfig, run


def _puppet_defaults() -> dict:
    PuppetConfig, _ = _import_puppet()
    quick = PuppetConfig.quick()
    defaults = {f.name: getattr(quick, f.name) for f in dataclasses.fields(PuppetConfig) if f.name != "weights"}
    defaults["workers"] = 1  # the sweep's workers already use every core
    for f in dataclasses.fields(type(quick.weights)):
        defaults[f"weights.{f.name}"] = getattr(quick.weights, f.name)
    return defaults


def run_puppet(params: dict) -> dict:
    """``PuppetConfig`` from the flat params (``weights.X`` sets ``PuppetWeights.X``); scalar results only."""
    PuppetConfig, run = _import_puppet()
    plain = {k: v for k, v in params.items() if not k.startswith("weights.")}
    config = PuppetConfig(**plain)
    weight_values = {k.split(".", 1)[1]: v for k, v in params.items() if k.startswith("weights.")}
    config.weights = dataclasses.replace(config.weights, **weight_values)
    with tempfile.TemporaryDirectory(prefix="sweep_puppet_") as folder:
        summary = run(config, os.path.join(folder, "out"))
    row = {k: v for k, v in summary.items() if isinstance(v, (int, float, bool, str)) or v is None}
    if isinstance(summary.get("starts"), list) and "best_start" in summary:
        row["best_final_cost"] = summary["starts"][summary["best_start"]].get("final_cost")
    return row


# ------------------------------------------------------------------ probe
PROBE_DEFAULTS = {"value": 1.0, "seconds": 0.0, "fail": False, "crash": False}


def run_probe(params: dict) -> dict:
    p = {**PROBE_DEFAULTS, **params}
    time.sleep(float(p["seconds"]))
    if p["crash"]:
        os._exit(17)  # a worker that dies mid-task, for the retry/record path
    if p["fail"]:
        raise StudyError(f"probe asked to fail (value {p['value']})")
    return {"square": float(p["value"]) ** 2, "pid": os.getpid()}


class _Lazy:
    """A study whose parameter table needs an import: built on first use, errors only then."""

    def __init__(self, name, run, defaults, description):
        self.name, self._run, self._defaults, self.description = name, run, defaults, description

    def load(self) -> Study:
        return Study(self.name, self._run, self._defaults(), self.description)


STUDIES: Dict[str, object] = {
    "compare": Study("compare", run_compare, COMPARE_DEFAULTS, "motion vs time-stretched copy"),
    "ex24": _Lazy("ex24", run_ex24, _ex24_defaults, "Example 2.4, one b-spline warp"),
    "puppet": _Lazy("puppet", run_puppet, _puppet_defaults, "the puppet imitates the dancer"),
    "probe": Study("probe", run_probe, PROBE_DEFAULTS, "diagnostic sleep/fail/crash task"),
}


def register_study(study: Study) -> None:
    """Add a study (in this process: for a remote cluster its module must be importable on the workers)."""
    STUDIES[study.name] = study


def get_study(name: str) -> Study:
    if name not in STUDIES:
        raise InputError(f"unknown study {name!r}; choose one of {sorted(STUDIES)}")
    entry = STUDIES[name]
    return entry.load() if isinstance(entry, _Lazy) else entry
