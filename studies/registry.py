"""The studies a sweep can run: each a config dataclass (its parameters) and ``run(config) -> dict of scalars``.

=========  ===========================================================================
name       one task
=========  ===========================================================================
compare    a synthetic motion vs its time-stretched, noisy copy: warped, DTW, Euclidean
ex24       Example 2.4's oscillator with one b-spline warp of ``K`` samples
puppet     ``studies.puppet.run(PuppetConfig)`` (imported only when asked for)
probe      diagnostic: sleeps ``seconds``, returns ``value**2``; ``fail`` raises, ``crash`` kills its worker
=========  ===========================================================================

A study's parameters are the fields of its config dataclass, with their
:func:`workbench.study.cli.option` rules (type, range, choices; the same ones as the
study's command line): ``compare`` :class:`CompareTask`, ``ex24`` ``studies.ex24.Ex24Config``
(its ``quick()`` settings) with one ``K`` for its ``Ks`` (:func:`ex24_task_type`), ``puppet``
``studies.puppet.PuppetConfig`` (its ``--quick`` settings, one worker process;
``weights.Q`` sets ``PuppetWeights.Q``), ``probe`` :class:`ProbeTask`.  A parameter
is named by its field name (``a.b`` for a nested field) or one of its option's
aliases (``num_knots`` for ``knots``).

``get_study(name)`` returns a :class:`Study`; ``Study.config(params)`` is the task's
config, every parameter checked (unknown names, then
:func:`~workbench.study.cli.validate_config`), one-line :class:`InputError` naming
the parameter otherwise.

>>> get_study("probe").config({"value": 2.0, "seconds": -1})
Traceback (most recent call last):
...
workbench.errors.InputError: seconds must be >= 0 s (got -1)
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import re
import tempfile
import time
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workbench.errors import InputError, StudyError
from workbench.study.cli import OptionSpec, config_options, option, validate_config

_OPTION_KEY = next(iter(option("")))  # the key of option()'s field metadata

__all__ = ["Study", "STUDIES", "get_study", "register_study", "CompareTask", "ProbeTask", "ex24_task_type"]


@dataclass(frozen=True)
class Study:
    """A sweepable study: ``run(config) -> {name: scalar}`` with ``config`` a ``config_type`` instance.

    ``base()`` gives the config a task starts from (default ``config_type()``); a task's
    parameters replace its fields (see :meth:`config`).
    """

    name: str
    run: Callable[[Any], dict]
    config_type: type
    base: Callable[[], Any] | None = None
    description: str = ""

    def _base(self) -> Any:
        return self.config_type() if self.base is None else self.base()

    def options(self) -> dict[str, OptionSpec]:
        """Every parameter by its name (``a.b`` for a nested field) and by each alias of its option."""
        names: dict[str, OptionSpec] = {}
        for spec in config_options(self.config_type):
            names[".".join(spec.path)] = spec
            for alias in spec.rules.get("aliases", ()):
                names.setdefault(alias.lstrip("-").replace("-", "_"), spec)
        return names

    @property
    def parameters(self) -> dict[str, object]:
        """``{name: default}`` of every parameter (aliases left out)."""
        base = self._base()
        return {".".join(spec.path): _get(base, spec.path) for spec in config_options(self.config_type)}

    def check(self, params: dict) -> dict:
        """``{name: OptionSpec}`` of ``params``; :class:`InputError` for an unknown name or one given twice."""
        options = self.options()
        unknown = sorted(set(params) - set(options))
        if unknown:
            raise InputError(
                f"study {self.name!r} has no parameter(s) {unknown}; its parameters are {sorted(self.parameters)}"
            )
        given: dict[tuple, str] = {}
        for name in params:
            path = options[name].path
            if path in given:
                raise InputError(
                    f"study {self.name!r}: parameters {given[path]!r} and {name!r} are the same "
                    "(one is an alias of the other): give one"
                )
            given[path] = name
        return {name: options[name] for name in params}

    def config(self, params: dict) -> Any:
        """The task's config: ``base()`` with ``params`` applied, validated; one-line :class:`InputError` if not."""
        specs = self.check(params)
        config = self._base()
        for name, value in params.items():
            spec = specs[name]
            if spec.kind is tuple and isinstance(value, list):
                value = tuple(value)
            config = _replace_path(config, spec.path, value)
        try:
            return validate_config(config)
        except InputError as error:
            raise InputError(self.in_parameter_names(str(error), params)) from None

    def in_parameter_names(self, message: str, params: dict = ()) -> str:
        """``message`` of :func:`validate_config` with every option flag (``--knots``) as the parameter's name
        (the alias when ``params`` names it so)."""
        names: dict[str, str] = {}
        for spec in config_options(self.config_type):
            for flag in (spec.flag, *spec.rules.get("aliases", ())):
                names[flag] = ".".join(spec.path)
        options = self.options()
        for name in params:
            if name in options:
                for flag in (options[name].flag, *options[name].rules.get("aliases", ())):
                    names[flag] = name
        return re.sub(r"--[A-Za-z][\w-]*", lambda m: names.get(m.group(0), m.group(0)), message)

    def failed_parameter(self, message: str, params: dict) -> str | None:
        """The name in ``params`` that a message of :meth:`config` starts with, if any."""
        for name in sorted(params, key=len, reverse=True):
            if message.startswith(name + " "):
                return name
        return None


def _get(config: Any, path: tuple) -> Any:
    for name in path:
        config = getattr(config, name)
    return config


def _replace_path(config: Any, path: tuple, value: Any) -> Any:
    if len(path) == 1:
        return dataclasses.replace(config, **{path[0]: value})
    return dataclasses.replace(config, **{path[0]: _replace_path(getattr(config, path[0]), path[1:], value)})


# ------------------------------------------------------------------ compare
@dataclass
class CompareTask:
    """One ``compare`` task: the motion ``a``, its re-timed noisy copy ``b``, the warped distance's settings."""

    samples: int = field(default=60, metadata=option("samples of each motion on [0, 1] s", minimum=4))
    stretch: float = field(default=1.4, metadata=option("b(t) = a(t ** stretch)", above=0.0))
    noise: float = field(default=0.02, metadata=option("standard deviation of b's noise", minimum=0.0))
    seed: int = field(default=0, metadata=option("seed of b's noise", minimum=0))
    R_v: float = field(
        default=1e-2, metadata=option("warp-rate weight of the warped distance", unit="1/s", minimum=0.0)
    )
    knots: int = field(
        default=30, metadata=option("knots of the warped distance's transcription", minimum=3, aliases=("--num-knots",))
    )
    max_iterations: int = field(default=150, metadata=option("solver iterations", minimum=1))
    tolerance: float = field(default=1e-3, metadata=option("optimality tolerance of the solver", above=0.0))
    affine: bool = field(default=False, metadata=option("add the affine output warp (36)"))


def run_compare(config: CompareTask) -> dict:
    """``a(t) = sin 2 pi t + 0.5 sin 6 pi t`` on [0, 1] s; ``b = a(t^stretch) + noise`` (seeded)."""
    from workbench.compare.distances import dtw_distance, euclidean_distance, warped_distance

    t = np.linspace(0.0, 1.0, config.samples)

    def a_of(s):
        return np.sin(2 * math.pi * s) + 0.5 * np.sin(6 * math.pi * s)

    rng = np.random.default_rng(config.seed)
    a = a_of(t)
    b = a_of(t ** float(config.stretch)) + float(config.noise) * rng.standard_normal(t.size)
    warped = warped_distance(
        a,
        b,
        R_v=float(config.R_v),
        affine=config.affine,
        num_knots=config.knots,
        max_iterations=config.max_iterations,
        tolerance=float(config.tolerance),
    )
    return {
        "warped": warped.value,
        "warped_exact": warped.exact,
        "warped_success": warped.success,
        "warped_seconds": warped.seconds,
        "dtw": dtw_distance(a, b).value,
        "euclidean": euclidean_distance(a, b).value,
    }


# ------------------------------------------------------------------ ex24
def _ex24_config_type():
    from studies.ex24 import Ex24Config

    return Ex24Config


@functools.cache
def ex24_task_type() -> type:
    """``Ex24Task``: ``studies.ex24.Ex24Config``'s fields (their rules; defaults from its ``quick()``), with
    the one b-spline sample count ``K`` (default 8, the rule of ``Ks``) in place of the list ``Ks``."""
    Ex24Config = _ex24_config_type()
    hints = typing.get_type_hints(Ex24Config)
    quick = Ex24Config.quick()
    Ks = next(f for f in dataclasses.fields(Ex24Config) if f.name == "Ks")
    k_rules = dict(Ks.metadata[_OPTION_KEY], help="samples K of the b-spline warp", aliases=())
    fields = [("K", int, field(default=8, metadata={_OPTION_KEY: k_rules}))]
    fields += [
        (f.name, hints[f.name], field(default=getattr(quick, f.name), metadata=f.metadata))
        for f in dataclasses.fields(Ex24Config)
        if f.name != "Ks"
    ]
    return dataclasses.make_dataclass(
        "Ex24Task", fields, namespace={"__module__": __name__, "__doc__": ex24_task_type.__doc__}
    )


def run_ex24(config) -> dict:
    """One b-spline-warp solve of Example 2.4 (``studies.ex24.make_problem``) with ``K`` samples."""
    from studies.ex24 import make_problem
    from workbench.optim.transcription import Transcription
    from workbench.warps.time import BSplineWarp

    values = {f.name: getattr(config, f.name) for f in dataclasses.fields(config) if f.name != "K"}
    study_config = dataclasses.replace(_ex24_config_type().quick(), Ks=(config.K,), **values)
    solution = Transcription(make_problem(study_config, BSplineWarp(config.K))).solve(
        solver=config.solver, tolerance=config.tolerance, max_iterations=config.max_iterations, record_history=False
    )
    return {
        "cost": solution.cost,
        "success": solution.success,
        "iterations": solution.iterations,
        "solve_seconds": solution.solve_seconds,
        "v_min": float(solution.v.min()),
        "v_max": float(solution.v.max()),
    }


# ------------------------------------------------------------------ puppet
def _import_puppet():
    try:
        from studies.puppet import PuppetConfig, run
    except Exception as error:  # noqa: BLE001 - a missing or broken study is reported when asked for
        raise StudyError(
            f"the puppet study cannot be imported ({type(error).__name__}: {error}); "
            "it is needed only for specs with 'study: puppet'"
        ) from error
    return PuppetConfig, run


def _puppet_base():
    PuppetConfig, _ = _import_puppet()
    return dataclasses.replace(PuppetConfig.quick(), workers=1)  # the sweep's workers already use every core


def run_puppet(config) -> dict:
    """``studies.puppet.run(config)`` into a temporary folder; scalar results only."""
    _, run = _import_puppet()
    with tempfile.TemporaryDirectory(prefix="sweep_puppet_") as folder:
        summary = run(config, os.path.join(folder, "out"))
    row = {k: v for k, v in summary.items() if isinstance(v, (int, float, bool, str)) or v is None}
    if isinstance(summary.get("starts"), list) and "best_start" in summary:
        row["best_final_cost"] = summary["starts"][summary["best_start"]].get("final_cost")
    return row


# ------------------------------------------------------------------ probe
@dataclass
class ProbeTask:
    """One ``probe`` task (diagnostic)."""

    value: float = field(default=1.0, metadata=option("the task returns its square"))
    seconds: float = field(default=0.0, metadata=option("time the task sleeps", unit="s", minimum=0.0))
    fail: bool = field(default=False, metadata=option("raise a StudyError"))
    crash: bool = field(default=False, metadata=option("kill the worker process"))


def run_probe(config: ProbeTask) -> dict:
    time.sleep(float(config.seconds))
    if config.crash:
        os._exit(17)  # a worker that dies mid-task, for the retry/record path
    if config.fail:
        raise StudyError(f"probe asked to fail (value {config.value})")
    return {"square": float(config.value) ** 2, "pid": os.getpid()}


class _Lazy:
    """A study whose config needs an import: built on first use, errors only then."""

    def __init__(self, name, run, load_config, description):
        self.name, self._run, self._load_config, self.description = name, run, load_config, description

    def load(self) -> Study:
        config_type, base = self._load_config()
        return Study(self.name, self._run, config_type, base, self.description)


def _load_ex24():
    try:
        return ex24_task_type(), None
    except Exception as error:  # noqa: BLE001 - a missing or broken study is reported when asked for
        raise StudyError(
            f"the ex24 study cannot be imported ({type(error).__name__}: {error}); "
            "it is needed only for specs with 'study: ex24'"
        ) from error


def _load_puppet():
    PuppetConfig, _ = _import_puppet()
    return PuppetConfig, _puppet_base


STUDIES: dict[str, object] = {
    "compare": Study("compare", run_compare, CompareTask, description="motion vs time-stretched copy"),
    "ex24": _Lazy("ex24", run_ex24, _load_ex24, "Example 2.4, one b-spline warp"),
    "puppet": _Lazy("puppet", run_puppet, _load_puppet, "the puppet imitates the dancer"),
    "probe": Study("probe", run_probe, ProbeTask, description="diagnostic sleep/fail/crash task"),
}


def __getattr__(name: str):
    if name == "Ex24Task":  # the made class, by its name (so that its instances pickle)
        return ex24_task_type()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def register_study(study: Study) -> None:
    """Add a study (in this process: for a remote cluster its module must be importable on the workers)."""
    STUDIES[study.name] = study


def get_study(name: str) -> Study:
    if name not in STUDIES:
        raise InputError(f"unknown study {name!r}; choose one of {sorted(STUDIES)}")
    entry = STUDIES[name]
    return entry.load() if isinstance(entry, _Lazy) else entry
