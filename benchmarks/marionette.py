"""Benchmark: the marionette's ``f`` and its Jacobian per knot, closed form vs Drake ``MultibodyPlant``.

``python -m benchmarks.marionette`` (``make bench-marionette``) evaluates, on the same random
hanging states, in one run:

* closed form (:class:`workbench.marionette.system.Marionette`): ``f`` alone; the implicit
  residual ``R`` with ``R_x``, ``R_F = M`` (what the transcription calls at every knot); and
  the explicit ``f_jacobians`` (``f_x`` by the implicit function theorem);
* Drake: the same ``f`` from ``MultibodyPlant.EvalTimeDerivatives`` with the string forces
  ``-J^T grad U`` applied at the generalized-force input port (double), and with the
  Jacobian by ``AutoDiffXd`` through ``plant.ToAutoDiffXd()`` (30 derivatives: q, nu, p);

and prints microseconds per knot and the ratio Drake / closed form side by side.
"""

from __future__ import annotations

import os
import platform
import sys
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from workbench.marionette.body_plan import STRINGS
from workbench.marionette.model import load_marionette_plant, marionette_body_name
from workbench.marionette.system import Marionette
from workbench.study.cli import option, study_main, validate_config
from workbench.study.output import check_output_folder, study_output_dir, write_json


def _states(system, count, seed):
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(count):
        q = rng.normal(size=11) * 0.3
        rho = system.points(q)
        p = np.zeros((4, 2))
        for i, (k, j) in enumerate(STRINGS):
            p[j] = rho[k] + [0.0, system.parameters.rest_lengths[i]] + rng.normal(size=2) * 0.01
        states.append(np.concatenate([q, rng.normal(size=11), p.ravel()]))
    return states


class DrakeMarionette:
    """``f`` of the marionette through a ``MultibodyPlant`` (double or AutoDiffXd) with the strings as applied forces."""

    def __init__(self, system: Marionette, autodiff: bool):
        from pydrake.multibody.tree import JacobianWrtVariable

        plant, _ = load_marionette_plant(system.parameters.source)
        self.plant = plant.ToAutoDiffXd() if autodiff else plant
        self.context = self.plant.CreateDefaultContext()
        self.autodiff = autodiff
        self.system = system
        self.idx = system.parameters.drake_q_index
        self.frames = [self.plant.GetBodyByName(marionette_body_name(k)).body_frame() for k, _ in STRINGS]
        self.coms = [plant.GetBodyByName(marionette_body_name(k)).default_com() for k, _ in STRINGS]
        self.js = [j for _, j in STRINGS]
        self.kV = JacobianWrtVariable.kV
        self.port = self.plant.get_applied_generalized_force_input_port()
        par = system.parameters
        self.k1, self.k2, self.l2 = par.k1, par.k2, np.asarray(par.rest_lengths) ** 2

    def _string_generalized_force(self, p):
        plant, ctx, world = self.plant, self.context, self.plant.world_frame()
        tau = np.zeros(11, dtype=object if self.autodiff else float)
        for i, (frame, com) in enumerate(zip(self.frames, self.coms)):
            rho = plant.CalcPointsPositions(ctx, frame, com.reshape(3, 1), world)[[0, 2], 0]
            J = plant.CalcJacobianTranslationalVelocity(ctx, self.kV, frame, com, world, world)[[0, 2]]
            delta = rho - p[2 * self.js[i] : 2 * self.js[i] + 2]
            d2 = delta[0] * delta[0] + delta[1] * delta[1]
            s = 2.0 * self.k2 * self.k1 * np.exp(self.k2 * (d2 - self.l2[i]))
            tau = tau - J.T @ (s * delta)
        return tau

    def f(self, x, u):
        """``dx/dt`` (30,) in our coordinate order; AutoDiff: also ``f_x`` (30, 30)."""
        from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

        if self.autodiff:
            xs = InitializeAutoDiff(x).ravel()
        else:
            xs = x
        qv = np.zeros(22, dtype=xs.dtype)
        qv[self.idx] = xs[:11]
        qv[11 + self.idx] = xs[11:22]
        self.plant.SetPositionsAndVelocities(self.context, qv)
        tau = self._string_generalized_force(xs[22:])
        self.port.FixValue(self.context, tau)
        xdot = self.plant.EvalTimeDerivatives(self.context).CopyToVector()
        vdot = xdot[11:][self.idx]
        qdot = xdot[:11][self.idx]
        f = np.concatenate([qdot, vdot, np.asarray(u, dtype=xs.dtype)])
        if not self.autodiff:
            return f
        value = ExtractValue(f).ravel()
        grad = np.zeros((30, 30))
        grad[:22] = ExtractGradient(f[:22])
        return value, grad


def _per_call_us(fn, states, repeats):
    fn(states[0])  # warm caches
    start = time.perf_counter()
    for _ in range(repeats):
        for x in states:
            fn(x)
    return (time.perf_counter() - start) / (repeats * len(states)) * 1e6


def measure(count=20, repeats=20, seed=0):
    system = Marionette()
    states = _states(system, count, seed)
    u = np.zeros(8)
    zero_a = np.zeros(11)
    drake = DrakeMarionette(system, autodiff=False)
    drake_ad = DrakeMarionette(system, autodiff=True)

    # the two evaluations agree (so the timings compare like with like)
    for x in states[:3]:
        f_mine, f_x_mine, _, _ = system.f_jacobians(x, u)
        f_ad, f_x_ad = drake_ad.f(x, u)
        assert np.allclose(drake.f(x, u), f_mine, rtol=1e-8, atol=1e-8), "f differs from Drake"
        assert np.allclose(f_ad, f_mine, rtol=1e-8, atol=1e-8)
        assert np.allclose(f_x_ad, f_x_mine, rtol=1e-7, atol=1e-7 * np.abs(f_x_ad).max()), (
            "f_x differs from Drake AutoDiff"
        )

    slow_repeats = max(2, repeats // 10)
    numpy_ref = Marionette(parameters=system.parameters, compiled=False)
    drake_ad_us = _per_call_us(lambda x: drake_ad.f(x, u), states, slow_repeats)  # one measurement, used for both rows
    rows = [
        (
            "f alone",
            _per_call_us(lambda x: system.f(x, u), states, repeats),
            _per_call_us(lambda x: drake.f(x, u), states, repeats),
            "closed-form f vs MBP EvalTimeDerivatives (double)",
        ),
        (
            "f + Jacobian (implicit R, R_x, M)",
            _per_call_us(lambda x: system.residual(x, None, 0.0, zero_a), states, repeats),
            drake_ad_us,
            "closed-form residual vs MBP AutoDiffXd f, f_x",
        ),
        (
            "f + Jacobian (explicit f_jacobians)",
            _per_call_us(lambda x: system.f_jacobians(x, u), states, repeats),
            drake_ad_us,
            "closed-form f_x (IFT) vs MBP AutoDiffXd f, f_x",
        ),
    ]
    if system.compiled:  # the same formulas in plain numpy (the fallback without numba)
        drake_f_x = rows[1][2]
        rows += [
            ("  numpy reference: f alone", _per_call_us(lambda x: numpy_ref.f(x, u), states, repeats), rows[0][2], ""),
            (
                "  numpy reference: R, R_x, M",
                _per_call_us(lambda x: numpy_ref.residual(x, None, 0.0, zero_a), states, repeats),
                drake_f_x,
                "",
            ),
            (
                "  numpy reference: f_jacobians",
                _per_call_us(lambda x: numpy_ref.f_jacobians(x, u), states, repeats),
                drake_f_x,
                "",
            ),
        ]
    return rows


def _cpu_name():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


@dataclass
class MarionetteBenchConfig:
    """Settings of the benchmark (``--quick``: a few states, for the tests)."""

    states: int = field(default=20, metadata=option("random hanging states evaluated", minimum=1))
    repeats: int = field(default=20, metadata=option("repetitions of each evaluation per state", minimum=1))
    seed: int = field(default=0, metadata=option("seed of the states", minimum=0))

    @classmethod
    def quick(cls) -> MarionetteBenchConfig:
        return cls(states=3, repeats=3)


def run(config: MarionetteBenchConfig, out) -> dict:
    """Time every evaluation, print the table, write ``out/summary.json``."""
    validate_config(config)
    check_output_folder(out)
    rows = measure(config.states, config.repeats, config.seed)
    print(
        f"machine: {_cpu_name()}, {os.cpu_count()} cores, python {platform.python_version()}; "
        f"compiled kernels: {Marionette().compiled}"
    )
    print(f"{'evaluation per knot':38s} {'closed form us':>15s} {'Drake us':>10s} {'ratio':>8s}")
    for name, mine, theirs, _ in rows:
        print(f"{name:38s} {mine:15.1f} {theirs:10.1f} {theirs / mine:8.1f}x")
    summary = {
        "machine": _cpu_name(),
        "cores": os.cpu_count(),
        "compiled": Marionette().compiled,
        "rows": [
            {"evaluation": n, "closed_form_us": a, "drake_us": b, "ratio": b / a, "what": w} for n, a, b, w in rows
        ],
        "settings": asdict(config),
    }
    with study_output_dir(out, "bench-marionette") as folder:
        write_json(folder / "summary.json", summary)
    return summary


def main(argv=None) -> int:
    return study_main(
        "benchmarks.marionette",
        MarionetteBenchConfig,
        run,
        argv,
        description=__doc__,
        report=lambda summary, out: f"bench-marionette: -> {out}/summary.json",
    )


if __name__ == "__main__":
    sys.exit(main())
