"""The puppet imitates a dancer (paper section 3.3, Figs. 6, 7, 8): the project's main study.

    python -m studies.puppet --out DIR [--quick] [--reference PATH [--asf PATH]] [options; see --help]

No reference: the built-in dancer.  ``K`` random sinusoid starts plus one start warmed
by DTW, solved independently in parallel over the machine's cores.  Each start's answer is
then re-simulated on the referee (Drake's multibody marionette, docs/referee.md: open loop,
in 0.5 s windows, under a TVLQR, and with --plant-checks from a perturbed start and with the
strings' k1 off by +-5 %), also in the worker processes; ``--no-referee`` skips it.
"""

from __future__ import annotations

import os
import sys
import time
from concurrent.futures import as_completed
from dataclasses import asdict, dataclass, field

import numpy as np

from workbench.errors import InputError, SolverError, WorkbenchError
from workbench.marionette.system import NUM_P, NUM_Q
from workbench.puppet.problem import PuppetWeights
from workbench.study.cli import option, study_main, validate_config
from workbench.study.output import check_output_folder, study_output_dir, write_json
from workbench.study.workers import process_pool

#: the default graded mesh, laid out by the answers' local errors (each interval re-simulated by the referee from the
#: answer's state at its start; workbench.referee.refinement.local_errors, docs/schemes.md): the puppet starts
#: hanging at rest and is yanked, and its first 50 ms need 2.5 ms steps (local errors up to 2.5e-7 m); after them
#: the previous mesh's 2.5 ms steps to 0.3 s were 5e-10 m, so 5 ms there; 10 ms to 0.7 s, where it settles; 30 ms;
#: and 10 ms over the last 0.5 s, the referee's last window, where the motion ends free (no terminal condition):
#: on an earlier mesh (10 ms only from 5.7 s, 715 points) every start's largest windowed drift was there, at
#: tau = 6 s, grown from the 30 ms steps of [5.5, 5.7] s.  And 1.25 ms over the first 10 ms: the first window's drift
#: is made by the first interval, the yank from rest (its local error ~2e-7 m grown ~1e4-fold by 0.5 s;
#: refinement.window_drift), and the livelier answers of longer solves outgrew 2.5 ms there: with 2.5 ms from the
#: start (641 points) two studies of 2026-12-23 (fifth session, 86-99 iterations a start) each had one start of
#: five past the 5 mm bar, 5.38 and 11.33 mm in the first window; with these 649 points the same day every start
#: stayed within 2.64 mm, costs 2.271 / 1.899 / 1.865 / 2.083 / 2.019 against 1.959 / 1.976 / 1.853 / 2.171 / 2.062.
#: Then 25 ms over [0.7, 5.5] s instead of 30 (2026-12-24, seventh session): the answers of the coarse-mesh stage
#: are livelier (open-loop growth e^(10.9 t) against e^(9.4 t)), and on 30 ms the DTW start's drifted 8.72 mm in
#: the window [3.0, 3.5] s (its local errors no larger than the others', 1.4e-5 m, but grown faster there); the
#: local error falls as h^5, so 25 ms cuts it to 0.40 times; the same start solved on 25 ms drifted 0.37 mm (713 points).
#: (With the handles' weight R_u = 0.1, whose answers converge given time, a converged answer drifted 6.97 mm in the
#: first window on these 5 ms steps over [0.05, 0.3] s and 2.96 mm on 2.5 ms: such answers want
#: 0.01:0.00125,0.3:0.0025,0.7:0.01,5.5:0.025,6:0.01, 813 points; docs/schemes.md, 2026-12-24, eighth session.)
#: That is the default since the fourteenth session, with R_u 0.1: 2.5 ms steps over [0.01, 0.3] s, 813 points.
DEFAULT_MESH = "0.01:0.00125,0.3:0.0025,0.7:0.01,5.5:0.025,6:0.01"
#: The coarser mesh each start first descends on (mesh continuation): 237 points against the default's 813, an
#: iteration ~0.24 s against ~1.2 s.  Not faithful itself; its answer, read on the default mesh, starts the solve
#: there.  90 ms steps over [0.3, 5.5] s since 2026-12-24 (twelfth session; 60 ms and 295 points before): the
#: coarse stage of the converging program is most of a start's iterations, and on 90 ms steps they cost two thirds.
DEFAULT_COARSE_MESH = "0.05:0.005,0.3:0.01,5.5:0.09,6:0.02"


@dataclass
class PuppetConfig:
    """Settings of the study; the defaults are the README's run (``make study``)."""

    reference: str | None = field(
        default=None, metadata=option("a BVH file, or an AMC file with --asf (default: the built-in dancer)")
    )
    asf: str | None = field(default=None, metadata=option("the ASF skeleton of an AMC --reference"))
    fps: float | None = field(
        default=None,
        metadata=option("frame rate of the clip (AMC default 120; overrides a BVH's Frame Time)", unit="Hz", above=0.0),
    )
    seconds: float = field(default=6.0, metadata=option("length of the dance imitated", unit="s", above=0.0))
    knots: int | None = field(
        default=None,
        metadata=option("uniform knots instead of the default graded mesh (--mesh wins if both are given)", minimum=10),
    )
    # Hermite-Simpson on a graded mesh: the answer the referee reproduces (docs/schemes.md, measured: windowed
    # drift ~1 mm RMS / 2.4 mm max against 50 mm RMS for the trapezoid on 201 uniform knots).
    scheme: str = field(
        default="hermite_simpson",
        metadata=option("the collocation scheme (docs/schemes.md)", choices=("trapezoid", "hermite_simpson")),
    )
    mesh: str | None = field(
        default=None,
        metadata=option(
            f"a graded mesh UNTIL:STEP,... in seconds (default {DEFAULT_MESH}: 1.25 ms steps to 0.01 s, 2.5 ms to 0.3 s, "
            "10 ms to 0.7 s, 25 ms to 5.5 s, then 10 ms), steps cut to fit; segments past --seconds "
            "are dropped"
        ),
    )
    # A servo's: a 20 kg cm servo turning a 30 cm lever whose tip carries a quarter of the 0.8 kg puppet,
    # (2 N m / 0.3 m - 0.2 kg g) / ~0.23 kg ~ 20 m/s^2 (README).  The handles then start at rest.
    handle_acceleration: float = field(
        default=20.0,
        metadata=option(
            "bound on the handles' acceleration |du/dt| in system time (inf: none); the handles start at rest",
            unit="m/s^2",
            above=0.0,
        ),
    )
    starts: int = field(default=4, metadata=option("random sinusoid starts (one DTW start is added)", minimum=1))
    seed: int = field(default=0, metadata=option("seed of the random starts", minimum=0))
    # The workbench's Gauss-Newton SQP on the transcription (workbench.optim.gauss_newton), not SNOPT or IPOPT:
    # at 201 knots (10k variables, 8.4k nonlinear constraints) SNOPT's cold-start QP alone takes minutes
    # and IPOPT's quasi-Newton iterations 1.5-3 s each, where one Gauss-Newton step takes ~0.14 s in a
    # worker and ten of them go further than either in a minute (README).
    solver: str = field(
        default="gauss_newton",
        metadata=option(
            "the solver of every start (casadi_ipopt: IPOPT with exact Hessians)",
            choices=("gauss_newton", "casadi_ipopt", "snopt", "ipopt"),
        ),
    )
    # The Lagrangian's curvature in the model (GaussNewtonOptions.curvature, docs/gauss_newton.md).  Convexified per
    # point (the default until 2026-12-23): measured on the then default program at 120 s, 3.47 and 3.49 from starts 0 and 1 against plain Gauss-Newton's
    # 4.18 and 5.08, whose model overpredicted every step.  The exact curvature (inertia-corrected) converges
    # further since its shift keeps IPOPT's memory (five starts on 743 points, 106 s: 1.919-2.369, scaled KKT
    # 1.3e-3-5.1e-3, against the convexified 2.004-2.533, KKT 0.046-0.399), but its livelier answers outgrew the
    # previous 715- and 743-point meshes: one start of five drifted 5.57-5.70 mm in a 0.5 s window (bar 5 mm).
    # On the default mesh laid out by the local errors (641 points) it is the default since 2026-12-23: five starts
    # 2.044-2.375 (scaled KKT 1.0e-3-9.6e-3), all faithful (<= 2.64 mm), against the convexified curvature's
    # 2.340-2.778 (KKT 0.037-0.32) on the same mesh and 2.322-2.736 on 715 points, the same day (docs/gauss_newton.md).
    # (On the 641 points longer solves later outgrew the first window: the mesh's comment, DEFAULT_MESH.)
    # The quick run keeps plain Gauss-Newton (30 s instead of 51 s, measured; the tests run it many times).
    curvature: str = field(
        default="exact",
        metadata=option(
            "the Gauss-Newton model's curvature: the cost's only, with the constraints' convexified, or exact (inertia-corrected)",
            choices=("gauss_newton", "convexified", "exact"),
        ),
    )
    # The rollout keeps every trial point on the dynamics, but each trial is then a rollout of a motion that is
    # unstable open loop, and the feasible path crawls: start 0 went 3.4491 -> 3.4482 over its last 60 s.  Without
    # it (an infeasible-path SQP, chord corrections onto the linearised constraints) the five default starts ended
    # 2.162 / 2.780 / 2.813 / 2.918 / 2.967 against 3.448 / 4.319 / 3.641 / 3.621 / 3.102, all faithful on the
    # default mesh (measured, 2026-12-18; on the previous 60 ms mesh three of them drifted 27-41 mm in a window).
    feasible_path: bool = field(
        default=False,
        metadata=option(
            "Gauss-Newton: make every trial point feasible by the scheme's rollout (else chord corrections)"
        ),
    )
    # Late in a solve the linear rows' fraction to the boundary cuts nearly every step (start 2 continued to 660 s:
    # 250 of the 260 steps after iteration 100, mean a = 0.16, the barrier at 3.2e-5): the QP's quadratised barrier
    # is blind to the rows it crosses.  Once the barrier is at most 1e-4, Newton steps on the model with the rows'
    # exact barrier (GaussNewtonOptions.barrier_model_steps) take a cut step to that model's minimiser instead:
    # three starts' 106 s answers continued 106 s with the barrier at 3.2e-5, 1.342 / 1.346 / 1.629 against
    # 1.424 / 1.487 / 1.693 without (2 steps: 1.389 / 1.566; 6: 1.291 / 1.414).  Earlier in a solve they do not pay
    # (every cut step, five starts from scratch: a tie, mean 1.918 against 1.904), so within the study's 106 s they
    # act only on its last iterations (2026-12-23, sixth session; docs/gauss_newton.md).
    barrier_model_steps: int = field(
        default=4,
        metadata=option(
            "Gauss-Newton: Newton steps on the barrier model when the input-rate rows cut a step once the barrier "
            "is at most 1e-4 (0: never)",
            minimum=0,
        ),
    )
    # When each barrier problem counts as solved (GaussNewtonOptions.barrier_solved_factor): its predicted decrease
    # below this times the barrier's weight (times 1 + cost).  Measured 2026-12-24 (tenth session,
    # docs/gauss_newton.md).  On the well-posed program (R_u 0.1, 813 points) 0.1 on the coarse mesh lets its
    # global descent run while the barrier is large, where no step needs the barrier model: coarse starts 2 and 3
    # converged in 90.4 / 89.0 s against 143.6 / 181.7 s, and with --coarse-barrier-solved-factor 0.1 all five starts
    # converged at 179-224 s (at 1: four, at 194-270 s, one stopped at 361 s).  On the default mesh 0.1 made each
    # level crawl (start 1's stage 85 iterations, 133 s and going, against 30 and 52 s).  So 0.1 on the coarse mesh
    # only, the default since the converging program became the default (2026-12-24, fourteenth session).  (On the
    # earlier default program, R_u 0.02 and 106 s, 0.1 on the coarse mesh had found livelier answers, 1.131-1.347
    # against 1.232-1.416, that its 713 points did not carry: the best drifted 22.7 mm RMS / 231 mm in a 0.5 s
    # window, another 6.17 mm; bench bp13.)
    barrier_solved_factor: float = field(
        default=1.0,
        metadata=option(
            "Gauss-Newton on the default mesh (and the refinement): a barrier problem on the input-rate rows is "
            "solved, and its weight falls, once a step's predicted decrease is below this times the weight "
            "(times 1 + cost)",
            above=0.0,
        ),
    )
    coarse_barrier_solved_factor: float = field(
        default=0.1,
        metadata=option("the same on --coarse-mesh", above=0.0),
    )
    # Which cut steps take them, on the default mesh (GaussNewtonOptions.barrier_model_cut): those the rows cut below
    # 0.3 since 2026-12-24 (1 before: every cut step).  A cut step that still goes a third of the way is worth
    # taking as it is; the model's four factorisations are for the steps cut to nothing.  Measured on the
    # converging program (R_u 0.1, 813 points), each start's stage replayed from its converged coarse answer (a
    # deterministic path; two replays side by side): 33 / 31 / 43 / 43 iterations with 16 / 15 / 24 / 25 uses of the
    # model at every cut, 30 / 30 / 46 / 45 with 12 / 12 / 15 / 17 at 0.3, all converged (scaled KKT <= 7.9e-7):
    # 80 -> 56 uses, 320 -> 224 factorisations, for one iteration more in 150; wall time 408 -> 351 s in all (paired
    # runs, +-20 % noise).  On the coarse mesh every cut keeps them: at 0.3 / 0.1 start 2 was at 1.4280 / 1.4324
    # after 141 s against 1.4240 at every cut (docs/gauss_newton.md).
    barrier_model_cut: float = field(
        default=0.3,
        metadata=option(
            "Gauss-Newton on the default mesh (and the refinement): the barrier model's Newton steps only for steps "
            "the input-rate rows cut below this fraction (1: every cut step)",
            above=0.0,
            maximum=1.0,
        ),
    )
    coarse_barrier_model_cut: float = field(
        default=1.0,
        metadata=option("the same on --coarse-mesh", above=0.0, maximum=1.0),
    )
    # A trial that the chord corrections leave off the dynamics is taken on watch (GaussNewtonOptions.
    # watchdog_violation) when the objective fell and it is at most this far off: the next iteration's Newton step,
    # with its own Jacobian, corrects it, and the step is kept if the merit has fallen after that one.
    watchdog_violation: float = field(
        default=0.01,
        metadata=option(
            "Gauss-Newton: take a trial the chord corrections leave at most this far off the constraints on watch "
            "(0: never)",
            minimum=0.0,
        ),
    )
    # With the exact curvature, the constraints' curvature is convexified while the iterate is further than this
    # off the dynamics (GaussNewtonOptions.exact_curvature_violation): from a coarse answer 2.0 off the default
    # mesh's dynamics the exact model needed inertia shifts growing to 51 and its steps were cut to a = 0.002.
    exact_curvature_violation: float = field(
        default=1e-4,
        metadata=option(
            "Gauss-Newton with the exact curvature: convexify the constraints' curvature while the violation is "
            "above this (0: never)",
            minimum=0.0,
        ),
    )
    # ... and with this, only after the inertia correction needed a shift above it (GaussNewtonOptions.
    # exact_curvature_shift): convexified from every coarse answer, a stage whose exact opening needed no shift
    # crawled (start 2: 55 iterations in 100 s against 38 to convergence in 81 s).
    exact_curvature_shift: float = field(
        default=0.0,
        metadata=option(
            "Gauss-Newton with the exact curvature: convexify (as --exact-curvature-violation says) only once an "
            "inertia shift above this was needed (0: from the start)",
            minimum=0.0,
        ),
    )
    # The second stage (workbench.optim.casadi_ipopt), off by default.  Gauss-Newton's feasible path falls fast at
    # first and then crawls, where IPOPT with the exact Hessian from its answer keeps going: on start 0, one
    # process, Gauss-Newton 60 s -> 3.556 then IPOPT 60 s -> 2.299, against Gauss-Newton alone 120 s -> 3.449.
    # But its answers are livelier (open-loop growth e^(9 t)-e^(10 t)) and the default mesh is not faithful for
    # them: with --ipopt-seconds 60, two of five starts drifted 12 and 21 mm in a 0.5 s window (bar 5 mm), and on
    # 30 ms steps after 0.7 s one still 7.2 mm (measured, docs/gauss_newton.md).
    ipopt_seconds: float = field(
        default=0.0,
        metadata=option(
            "the last S seconds of each solve go to IPOPT with exact Hessians (CasADi), warm-started from the "
            "Gauss-Newton answer (0: Gauss-Newton throughout; --solver gauss_newton only)",
            unit="s",
            minimum=0.0,
        ),
    )
    # The mesh adapted to the answer (workbench.referee.refinement): after --adapt-after of the time, every interval is
    # re-simulated by the referee from the answer's state at its start, those whose error is above the tolerance are
    # split as the scheme's local order says, and the solve goes on there, warm-started.  Off by default (measured,
    # docs/schemes.md): within a start's 106 s the finer program had time for 2 iterations, and one tolerance on the
    # local error splits the 30 ms steps (errors up to 7e-5 m, damped afterwards) before the first interval whose
    # 2e-7 m make most of the first window's drift (refinement.window_drift).
    adapt_tolerance: float = field(
        default=0.0,
        metadata=option(
            "split the mesh's intervals whose local error (one interval re-simulated by the referee from the "
            "answer's state at its start; the largest point's drift at its end) is above this, once, after "
            "--adapt-after of each start's time, and go on solving there (0: off)",
            unit="m",
            minimum=0.0,
        ),
    )
    adapt_after: float = field(
        default=0.6,
        metadata=option(
            "the fraction of each start's time solved on the first mesh when --adapt-tolerance is set",
            above=0.0,
            below=1.0,
        ),
    )
    # Gauss-Newton declares convergence when a step's predicted decrease, about the KKT residual squared over the
    # curvature, is below this times (1 + cost).  1e-10 since 2026-12-24 (1e-6 before), measured: start 0 on the coarse
    # mesh "converged" at 1e-6 with a scaled KKT residual of 1.4e-4 (issue 16's bar is 1e-6); the 37-point program of
    # tests/test_study_puppet.py 2.3e-4 at 1e-6 and 1.3e-9 at 1e-10, five iterations later; with R_u = 0.1
    # on the default mesh 1e-9 ended at 1.5e-6 and 1e-10 at 4.8e-7.  (The time limit ends the default's starts first.)
    tolerance: float = field(default=1e-10, metadata=option("optimality tolerance of the solver", above=0.0))
    # Issue 16 asks that every start end within 120 s (warm-up included): on the default graded mesh a
    # convexified Gauss-Newton step takes 1-2 s in a worker beside another, so the time limit ends the starts.
    # The solve overruns its limit by the guess's rollout (~3 s) and by the last iteration's part that runs
    # past it (an iteration that would end past it is not started since 2026-12-21): at 115 s the DTW start took
    # 120.03 s in all (measured, bench-puppet), so 112 then.  Now 106: the study's five starts, their referees,
    # the plant checks and the refinement are ~1,100 CPU-s on two processes, and at 112 s per start the bench's
    # study took 583 s and then 607 s of its 10 minutes (the same work), its slowest start 119.2 s of the 120.
    # At 110 s (the bench of 2026-12-21, 507 s, slowest start 112.2 s) the starts went further, 1.916-2.413, and
    # start 1's answer, in another valley, drifted 5.09 mm in a 0.5 s window (bar 5 mm): kept at 106.
    #
    # Since 2026-12-24 (fourteenth session) the default program converges (R_u 0.1, the 813-point mesh): its five
    # starts took 91-111 s on two processes, so the limit is a cap, not the budget: a start that has not converged
    # by then ends labelled time_limit.
    time_limit: float = field(
        default=300.0, metadata=option("wall time per start, warm-up included", unit="s", above=0.0)
    )
    # Mesh continuation (the mesh-independence principle of discretised optimal control: Newton-type iterations
    # follow nearly the same path on a coarse mesh and a fine one): each start descends first on a coarser mesh,
    # where an iteration costs about half, and its answer, read on the default mesh (the refinement's warm start),
    # starts the solve there.  Measured, 2026-12-24 (seventh session): starts 0-2 (0 alone, 1 and 2 side by side),
    # 70 s on the coarse mesh then 36 s on the 649-point mesh of then: 1.378 / 1.316 / 1.329 against that mesh
    # alone's 1.588 / 1.624 / 1.658 (bench of 84da7f8), the KKT residual 2.5e-4-3.4e-4 against 8.4e-4-5.0e-3; the
    # bench of the change (713 points): 1.329 / 1.362 / 1.329 / 1.286 / 1.568, KKT 9.9e-5-6.1e-4 (README).
    coarse_mesh: str = field(
        default=DEFAULT_COARSE_MESH,
        metadata=option(
            "a graded mesh UNTIL:STEP,... on which each start first descends before the default mesh "
            "(mesh continuation; 'none': solve on the default mesh only)"
        ),
    )
    # How long on the coarse mesh (2026-12-24, the 713-point default, two starts side by side each): 0.65 (the bench
    # of db8d8f0) 1.329 / 1.362 / 1.329 / 1.568 for starts 0 / 1 / 2 / 4; 0.8: 1.201 / 1.313 / 1.195 / 1.274, 14-21
    # iterations left for the default mesh, every answer within 1.02 mm in every window; 0.9: starts 0 and 2 had 5
    # and 9 iterations there, KKT 0.085 and 0.069, and drifted 128 and 5.1 mm.  0.75 keeps a quarter more time than
    # 0.8 for the default mesh, short of that cliff.
    # With the converging program the coarse stage ends at its own convergence (37-55 s of a start), long before
    # its share of the cap; 0.7 is the share of the runs that measured it (2026-12-24, twelfth session).
    coarse_share: float = field(
        default=0.7,
        metadata=option("the fraction of each start's time spent on --coarse-mesh", above=0.0, below=1.0),
    )
    # A step count, not a time, so that a seed gives the same numbers on every run.  Useful in front
    # of SNOPT/IPOPT (measured: 150 steps took the cost 12.6 -> 4.1 in 18 s); Gauss-Newton needs none.
    descent_steps: int = field(
        default=0, metadata=option("steps of the paper's steepest descent before the solver (0: none)", minimum=0)
    )
    # A cap above what the time limit allows: with the compiled curvature 60 steps took 85-100 s, and three of
    # five starts ended at 60 steps, not at the time limit (measured); with 500 the time limit ends them.
    max_iterations: int = field(default=500, metadata=option("solver iterations per start", minimum=1))
    start_offset: float = field(
        default=0.0, metadata=option("start of the span in the clip", unit="s", minimum=0.0, aliases=("--offset",))
    )
    v_min: float = field(default=0.2, metadata=option("lower bound of the time-warp rate w'", above=0.0))
    v_max: float = field(default=5.0, metadata=option("upper bound of the time-warp rate w'", above=0.0))
    workers: int = field(default=0, metadata=option("worker processes (0: one per core)", minimum=0))
    referee: bool = field(
        default=True,
        metadata=option(
            "re-simulate every start's answer on Drake's multibody marionette: open loop, in 0.5 s windows, "
            "under a TVLQR (docs/referee.md)"
        ),
    )
    # Three more closed loops on the best answer, in a job of their own once it is known (on every start they
    # took ~50 s each on the default answers and put the study over 10 minutes).  The quick run leaves them out
    # to stay near 20 s on two cores.
    plant_checks: bool = field(
        default=True,
        metadata=option(
            "the referee's closed loop also from a perturbed start and with the strings' k1 +-5 % (the best start)"
        ),
    )
    # The refinement table: an optimum that is the marionette's, not the mesh's, keeps its cost on a mesh
    # twice as fine.  One more solve (the start's time limit) in a worker beside the referee.
    refine: bool = field(
        default=True,
        metadata=option("re-solve the best answer on a mesh twice as fine, warm-started from it (refinement table)"),
    )
    # The handles' weight R_u 0.1 (the library's default is 0.02): the program then has a strict minimum that
    # the solver reaches (docs/gauss_newton.md, "A strict minimum"); the study's default since 2026-12-24.
    weights: PuppetWeights = field(default_factory=lambda: PuppetWeights(R_u=0.1))

    @classmethod
    def quick(cls) -> PuppetConfig:
        # The iteration count, not the time limit, ends the quick solves, and Gauss-Newton is deterministic
        # (QDLDL: one thread, a fixed order), so a seed gives the same numbers; IPOPT is not (SPRAL).
        # The trapezoid on 31 knots: ~20 s with the referee on two cores.  A Hermite-Simpson mesh coarse enough
        # to be as fast (0.15 s steps) gives answers the referee takes 100 s each to re-simulate, a faithful one
        # (50 ms steps, 109 points) ~70 s in all (measured), and the tests run the quick study many times.
        return cls(
            seconds=1.5,
            scheme="trapezoid",
            knots=31,
            curvature="gauss_newton",
            starts=2,
            time_limit=300.0,
            max_iterations=60,
            plant_checks=False,
            feasible_path=True,  # as before the default changed: the quick runs and their tests were measured so
            barrier_model_steps=0,  # the same
            coarse_mesh="none",  # the same
            tolerance=1e-6,  # the same
            weights=PuppetWeights(),  # the same: R_u 0.02
            watchdog_violation=0.0,  # the same
            exact_curvature_violation=0.0,  # the same (its curvature is Gauss-Newton's anyway)
        )

    def check(self) -> None:
        if self.asf is not None and self.reference is None:
            raise InputError("--asf given without --reference")
        if self.v_min >= self.v_max:
            raise InputError(f"--v-min ({self.v_min:g}) must be below --v-max ({self.v_max:g})")
        self.weights.check()
        if self.mesh is not None:
            mesh_segments(self.mesh)
        if self.coarse_mesh != "none":
            mesh_segments(self.coarse_mesh, "--coarse-mesh")
        if self.adapt_tolerance > 0 and self.descent_steps > 0:
            raise InputError("--adapt-tolerance with --descent-steps: the warm-up's answer would be on the first mesh")

    @property
    def mesh_segments(self) -> list[tuple[float, float]] | None:
        """The graded mesh's ``[(until, step), ...]`` (``--mesh``, which wins over ``--knots``, else the default
        mesh unless ``--knots`` asks for uniform knots), or None for ``--knots`` uniform knots."""
        if self.mesh is not None:
            return mesh_segments(self.mesh)
        return None if self.knots is not None else mesh_segments(DEFAULT_MESH)


def mesh_segments(text: str, name: str = "--mesh") -> list[tuple[float, float]]:
    """``"0.3:0.0025,6:0.06"`` -> ``[(0.3, 0.0025), (6.0, 0.06)]``, or an :class:`InputError` naming the option ``name``."""
    segments = []
    for piece in text.split(","):
        try:
            until, step = (float(value) for value in piece.split(":"))
        except ValueError:
            raise InputError(f"{name}: {piece!r} is not UNTIL:STEP (seconds), e.g. 0.3:0.0025,6:0.06") from None
        if not (np.isfinite(until) and np.isfinite(step) and until > 0 and step > 0):
            raise InputError(f"{name}: {piece!r} needs a positive end and step")
        segments.append((until, step))
    if any(b[0] <= a[0] for a, b in zip(segments, segments[1:])):
        raise InputError(f"{name}: the segments' ends must increase, got {text!r}")
    return segments


def load_dancer(config: PuppetConfig):
    if config.reference is None:
        from workbench.mocap.builtin import builtin_dancer

        return builtin_dancer()
    from workbench.mocap.dancer_reference import load_clip

    return load_clip(config.reference, asf=config.asf, fps=config.fps)


def build_setup(config: PuppetConfig, refined: bool = False, mesh: np.ndarray | None = None):
    """The puppet problem of ``config`` (clip, span, weights and bounds validated here, before any solve);
    ``mesh``: on these knots (K,) instead of the config's (an answer's adapted mesh, :func:`answer_mesh`);
    ``refined``: with every knot interval halved (:func:`~workbench.referee.refinement.halved_mesh`)."""
    from workbench.optim.schemes import graded_knots, scheme_named
    from workbench.puppet.problem import build_puppet_problem

    segments = config.mesh_segments
    if mesh is None:
        mesh = None if segments is None else graded_knots(config.seconds, segments)
    if refined:
        from workbench.referee.refinement import halved_mesh

        mesh = halved_mesh(np.linspace(0.0, config.seconds, config.knots) if mesh is None else mesh)
    return build_puppet_problem(
        load_dancer(config),
        config.seconds,
        config.knots if mesh is None else mesh.size,
        config.weights,
        v_min=config.v_min,
        v_max=config.v_max,
        start_offset=config.start_offset,
        scheme=scheme_named(config.scheme),
        mesh=mesh,
        handle_acceleration=config.handle_acceleration,
    )


def answer_mesh(config: PuppetConfig, solution) -> np.ndarray:
    """The knots (K,) of the mesh ``solution`` lives on: its points, less Hermite-Simpson's midpoints (the mesh
    may be the config's or one adapted to the answer, ``--adapt-tolerance``)."""
    from workbench.optim.schemes import interval_ends, scheme_named

    tau = np.asarray(solution.tau, float)
    return tau[np.concatenate([[0], interval_ends(scheme_named(config.scheme), tau.size)])]


def answer_setup(config: PuppetConfig, solution):
    """The problem ``solution`` is an answer of: the config's on the answer's own mesh (:func:`answer_mesh`)."""
    return build_setup(config, mesh=answer_mesh(config, solution))


#: the referee's target accuracy when it estimates the local errors: 7 s a start instead of 16 s at the
#: referee's own 1e-10, the errors (1e-7-2e-5 m) within 1.4e-8 m of its (measured on a default answer)
ADAPT_ACCURACY = 1e-8
#: an adapted re-solve's answer replaces the first mesh's only as near the dynamics as this (or as the first's)
ADAPT_FEASIBLE = 1e-6


def adapt_and_resolve(config: PuppetConfig, setup, solution, seconds: float, progress=None):
    """``(solution, setup, transcription, record)``: ``solution`` (of ``setup``) re-solved, warm-started, for
    ``seconds`` on its mesh adapted to its local errors (:func:`~workbench.referee.refinement.local_errors` on
    the referee at :data:`ADAPT_ACCURACY`, :func:`~workbench.referee.refinement.adapted_mesh` at
    ``config.adapt_tolerance``), or the same answer when no interval is above the tolerance, or when the
    re-solve ends farther off the dynamics than :data:`ADAPT_FEASIBLE` and the first answer.  ``record``: the
    tolerance, the largest local error, the intervals above, the knots before and after, the seconds, and
    whether the re-solve's answer was kept.  The histories are both solves' end to end."""
    import dataclasses

    from workbench.optim.transcription import Transcription
    from workbench.referee.marionette_referee import MarionetteReferee
    from workbench.referee.refinement import adapted_mesh, local_errors, warm_start

    started = time.perf_counter()
    referee = MarionetteReferee(parameters=setup.system.parameters, accuracy=ADAPT_ACCURACY)
    errors = local_errors(solution, setup.problem, referee=referee, subdivisions=2)
    tolerance = config.adapt_tolerance
    mesh = adapted_mesh(errors.knots, errors.errors, tolerance, errors.order)
    record = {
        "tolerance": tolerance,
        "largest_local_error": errors.largest,
        "intervals_above": errors.above(tolerance),
        "num_knots_before": int(errors.knots.size),
        "num_knots_after": int(mesh.size),
        "estimate_seconds": time.perf_counter() - started,
        "kept": False,
    }
    if mesh.size == errors.knots.size:
        return solution, setup, None, record
    finer = build_setup(config, mesh=mesh)
    transcription = Transcription(finer.problem, rollout="discrete")
    guess = warm_start(solution, setup.problem, finer.problem)
    remaining = max(1.0, seconds - (time.perf_counter() - started))
    iterations = max(1, config.max_iterations - solution.iterations)
    resolved, _ = solve_program(
        dataclasses.replace(config, max_iterations=iterations), transcription, guess, remaining, progress
    )
    record["seconds"] = time.perf_counter() - started
    record["resolved_cost"] = float(resolved.cost)
    record["resolved_status"] = str(resolved.status)
    record["resolved_violation"] = float(resolved.max_constraint_violation)
    if resolved.max_constraint_violation > max(ADAPT_FEASIBLE, solution.max_constraint_violation):
        return solution, setup, None, record
    record["kept"] = True
    merged = dataclasses.replace(
        resolved,
        initial_cost=solution.initial_cost,
        iterations=solution.iterations + resolved.iterations,
        solve_seconds=solution.solve_seconds + record["seconds"],
        # the finer program's own start kept: its cost is another program's than the first mesh's last
        **_histories_end_to_end(solution, resolved, solution.solve_seconds + record["estimate_seconds"], skip=0),
        message=f"{solution.message}; then on the adapted mesh ({finer.problem.num_points} points): {resolved.message}",
    )
    return merged, finer, transcription, record


def adaptation_line(adaptation: dict) -> str:
    """What :func:`adapt_and_resolve` did, in one line."""
    line = (
        f"mesh adapted to its local errors (largest {_mm(adaptation['largest_local_error'])}, "
        f"{adaptation['intervals_above']} intervals above {_mm(adaptation['tolerance'])}): "
        f"{adaptation['num_knots_before']} -> {adaptation['num_knots_after']} knots"
    )
    if "resolved_cost" not in adaptation:
        return line + ", none split: not re-solved"
    line += f", re-solved {adaptation['resolved_cost']:.4f} ({adaptation['resolved_status']}"
    if not adaptation["kept"]:
        line += f"; off the dynamics by {adaptation['resolved_violation']:.1e}: the first mesh's answer kept"
    return line + ")"


def _resampled_guess(guess, tau_before: np.ndarray, tau_after: np.ndarray):
    """``guess`` with its per-point arrays interpolated linearly from the points ``tau_before`` to ``tau_after``
    (the first-order residual's reference point on an adapted mesh); ``c`` and parametric warps' ``theta`` kept."""
    from workbench.optim.solution import InitialGuess

    def moved(array):
        if array is None or np.shape(array)[:1] != tau_before.shape:
            return array
        values = np.asarray(array, float).reshape(tau_before.size, -1)
        columns = [np.interp(tau_after, tau_before, column) for column in values.T]
        return np.stack(columns, axis=1).reshape((tau_after.size,) + np.shape(array)[1:])

    return InitialGuess(x=moved(guess.x), u=moved(guess.u), v=moved(guess.v), theta=moved(guess.theta), c=guess.c)


def solver_options(
    solver: str,
    curvature: str = "convexified",
    feasible_path: bool = True,
    barrier_model_steps: int = 0,
    barrier_model_cut: float = 1.0,
    barrier_solved_factor: float = 1.0,
    watchdog_violation: float = 0.0,
    exact_curvature_violation: float = 0.0,
    exact_curvature_shift: float = 0.0,
) -> dict:
    """IPOPT's filter accepts trial points up to ``theta_max_fact`` times the initial infeasibility (at
    least 1); the starts are exactly feasible, and with the default 1e4 IPOPT wanders through wildly
    infeasible points (the cost climbing to 1e6 before coming back).  0.01 keeps it near the dynamics:
    measured, a monotone descent 12.6 -> 6.3 in 55 s at 201 knots, where the default had not come back."""
    if solver == "gauss_newton":
        return {
            "curvature": curvature,
            "rollout": feasible_path,
            "barrier_model_steps": int(barrier_model_steps),
            "barrier_model_cut": float(barrier_model_cut),
            "barrier_solved_factor": float(barrier_solved_factor),
            "watchdog_violation": float(watchdog_violation),
            "exact_curvature_violation": float(exact_curvature_violation) if exact_curvature_violation > 0 else np.inf,
            "exact_curvature_shift": float(exact_curvature_shift) if exact_curvature_shift > 0 else np.inf,
        }
    if solver != "ipopt":
        return {}
    # From a warm (descent) start, a small initial barrier parameter and bound push keep IPOPT where it
    # starts instead of re-centring the iterate first.
    return {
        "theta_max_fact": 0.01,
        "mu_init": 1e-6,
        "warm_start_init_point": "yes",
        "bound_push": 1e-9,
        "bound_frac": 1e-9,
        "mu_strategy": "monotone",
    }


def config_solver_options(config: PuppetConfig, feasible_path: bool, solver: str | None = None) -> dict:
    """:func:`solver_options` for ``solver`` (default ``config.solver``) with ``config``'s Gauss-Newton fields: the
    one place that maps the study's settings onto the solver's."""
    return solver_options(
        config.solver if solver is None else solver,
        config.curvature,
        feasible_path,
        config.barrier_model_steps,
        config.barrier_model_cut,
        config.barrier_solved_factor,
        config.watchdog_violation,
        config.exact_curvature_violation,
        config.exact_curvature_shift,
    )


#: IPOPT from a Gauss-Newton answer (feasible, near a minimum): a small barrier and bound push keep it there
#: instead of re-centring (with IPOPT's defaults, 3 iterations from a 60 s answer were 8.1 off the dynamics;
#: with these, 60 s took it 3.556 -> 2.299, measured), and ``theta_max_fact`` keeps its filter from accepting
#: iterates far off the dynamics: its limit is that factor times the start's infeasibility (at least 1), and with
#: the default 1e4 one start's stage climbed 4.07 -> 23 through such iterates, with 0.01 it fell to 3.62 (60 s,
#: same start, measured).  The price: on the quick 31-knot program IPOPT then creeps (1.158 after 2692 iterations
#: in 115 s, where without it it converged to 0.9878 in 116 iterations, measured).
IPOPT_WARM_START = {
    "mu_strategy": "adaptive",
    "mu_init": 1e-4,
    "bound_push": 1e-8,
    "bound_frac": 1e-8,
    "theta_max_fact": 0.01,
}


def solve_program(
    config: PuppetConfig,
    transcription,
    guess,
    time_limit: float,
    progress=None,
    feasible_path=None,
):
    """``(solution, stages)``: one program solved as the study solves it, in ``time_limit`` seconds.

    ``config.solver`` from ``guess``; with Gauss-Newton and ``config.ipopt_seconds > 0`` the last
    ``ipopt_seconds`` go to IPOPT with exact Hessians warm-started from its answer (skipped if Gauss-Newton
    converged).  The answer is IPOPT's if it is on the constraints (1e-6) and cheaper, else Gauss-Newton's;
    the solution's histories are both stages' end to end (seconds from the first stage's start), its
    ``solver`` names both.  ``stages``: per stage ``solver``, ``status``, ``cost``, ``iterations``,
    ``seconds``, ``max_constraint_violation``, ``message``.  ``feasible_path`` overrides the config's;
    ``progress(count, cost, elapsed)`` is called every 10 s, in the second stage with a fourth argument
    ``"IPOPT"`` (its iterations, ``elapsed`` from the first stage's start).
    """
    import dataclasses

    from workbench.optim.solution import InitialGuess
    from workbench.optim.status import SolveStatus

    started = time.perf_counter()
    feasible = config.feasible_path if feasible_path is None else feasible_path
    second_stage = config.ipopt_seconds if config.solver == "gauss_newton" else 0.0
    second_stage = min(second_stage, 0.75 * time_limit)
    first = transcription.solve(
        guess,
        solver=config.solver,
        tolerance=config.tolerance,
        max_iterations=config.max_iterations,
        time_limit=max(1.0, time_limit - second_stage),
        progress=progress,
        progress_seconds=10.0,
        solver_options=config_solver_options(config, feasible),
    )

    def stage(solution, seconds):
        return {
            "solver": solution.solver,
            "status": str(solution.status),
            "cost": float(solution.cost),
            "iterations": int(solution.iterations),
            "seconds": float(seconds),
            "max_constraint_violation": float(solution.max_constraint_violation),
            "message": solution.message,
        }

    first_seconds = time.perf_counter() - started
    stages = [stage(first, first_seconds)]
    if second_stage <= 0 or first.status is SolveStatus.CONVERGED:
        return first, stages
    warm = InitialGuess(x=first.x, u=first.u, theta=first.theta, c=first.c)

    def second_progress(count, cost, elapsed):  # IPOPT's iterations, the time from the first stage's start
        progress(count, cost, first_seconds + elapsed, "IPOPT")

    second = transcription.solve(
        warm,
        solver="casadi_ipopt",
        tolerance=config.tolerance,
        max_iterations=100000,
        time_limit=max(1.0, time_limit - (time.perf_counter() - started)),
        progress=None if progress is None else second_progress,
        progress_seconds=10.0,
        solver_options=IPOPT_WARM_START,
    )
    stages.append(stage(second, time.perf_counter() - started - first_seconds))
    better = second.max_constraint_violation <= 1e-6 and second.cost < first.cost
    chosen = second if better else first
    return (
        dataclasses.replace(
            chosen,
            solver=f"{first.solver}+casadi_ipopt",
            initial_cost=first.initial_cost,
            iterations=first.iterations + second.iterations,
            solve_seconds=time.perf_counter() - started,
            **_histories_end_to_end(first, second, first_seconds, skip=1),
            message=(
                f"{first.solver}: {first.message}; then {second.message}"
                + (
                    ""
                    if better
                    else f" (ended at {second.cost:.6g}, off by {second.max_constraint_violation:.1e}: the first stage's answer is kept)"
                )
            ),
        ),
        stages,
    )


def _histories_end_to_end(first, second, offset: float, skip: int) -> dict:
    """``cost_history``, ``cost_history_seconds`` and ``violation_history`` of two solves one after the other,
    ``second``'s times shifted by ``offset`` [s] and its first ``skip`` entries left out (1 when its start is
    ``first``'s end on the same program)."""
    return {
        "cost_history": list(first.cost_history) + list(second.cost_history[skip:]),
        "cost_history_seconds": list(first.cost_history_seconds)
        + [offset + stamp for stamp in second.cost_history_seconds[skip:]],
        "violation_history": list(first.violation_history) + list(second.violation_history[skip:]),
    }


def compile_kernels() -> float:
    """Compile (first run on a machine) or load from numba's on-disk cache the marionette kernels and the SQP's KKT
    assembly; seconds taken.

    Called once in the parent before the workers start, so that the workers load the cache instead of
    each compiling the same kernels, and once in each worker before its start's clock starts.
    """
    from workbench.marionette.system import Marionette
    from workbench.optim.gauss_newton import compile_kkt_assembly
    from workbench.puppet.problem import DEFAULT_HANDLES

    started = time.perf_counter()
    system = Marionette()
    rest = system.state(np.zeros(NUM_Q), p=DEFAULT_HANDLES)
    system.f_jacobians(rest, np.zeros(NUM_P))
    system.residual(rest, np.zeros(NUM_P), 0.0, np.zeros(NUM_Q))
    if system.compiled:  # the batched residual's and the convexified curvature's kernels
        system.residual_batch(rest[None], None, None, np.zeros((1, NUM_Q)), True)
        system.residual_curvature(rest[None], None, None, np.zeros((1, NUM_Q)), np.ones((1, NUM_Q)))
    compile_kkt_assembly()
    return time.perf_counter() - started


#: The coarse stage's answer, read on the start's own mesh, is solved there from its states (the infeasible path)
#: when they are at most this off that mesh's dynamics, else from its inputs' rollout (the feasible path): the
#: default meshes' 0.09-0.10 closed in the first iterations (measured, 2026-12-24); a 21-point quick mesh's answer
#: read on 37 points was 12 off and still 3.5 off after 8 iterations, the quick trapezoid's refinement 3.2 and 0.84
#: after 60 (REFINE_CHORD_REACH).  2.0 since a converged coarse answer (R_u = 0.1) read on the default mesh was 1.5
#: off (its handles at their acceleration bound, the violent start on 5-10 ms steps): from its states the solve
#: was on the dynamics in 9 iterations and converged in 30; from its rollout (the reach 1.0) it ended at 6.04
#: against 1.42 (the rollout of a motion unstable open loop is another motion; measured, 2026-12-24).  4.0 since
#: start 3's answer on the 237-point coarse mesh (the thirteenth session's path) was 2.03 off: its rollout climbed
#: to 9.7 and ended at 6.006 at the 360 s limit, and from its states the solve was on the dynamics in 9 iterations
#: (the same session's replay); the same start's answers on other paths were 1.996 and 1.998 off.
COARSE_CHORD_REACH = 4.0


def start_guess(config: PuppetConfig, setup, kind: str, index: int):
    """Start ``index``'s initial guess on ``setup``'s points: the DTW start, or the seeded random sinusoids."""
    from workbench.puppet.problem import dtw_start, random_start

    return dtw_start(setup) if kind == "dtw" else random_start(setup, config.seed * 1000 + index)


def coarse_stage_config(config: PuppetConfig) -> PuppetConfig:
    """The config of ``config``'s coarse-mesh stage: its mesh (no knots, no adaptation) and the coarse mesh's own
    barrier settings (the fields' comments: measured per mesh); the program on it is ``build_setup`` of this."""
    import dataclasses

    return dataclasses.replace(
        config,
        mesh=config.coarse_mesh,
        knots=None,
        adapt_tolerance=0.0,
        barrier_model_cut=config.coarse_barrier_model_cut,
        barrier_solved_factor=config.coarse_barrier_solved_factor,
    )


def coarse_warm_start(solution, coarse_problem, transcription) -> tuple:
    """``(warm, cost, violation, feasible_path)``: the coarse answer ``solution`` (of ``coarse_problem``) read on
    ``transcription``'s points (:func:`~workbench.referee.refinement.warm_start`, states included), its cost and
    largest constraint violation there, and the path the solve takes from it: the infeasible one from the states (their
    rollout would be another motion: unstable open loop) unless they are more than :data:`COARSE_CHORD_REACH` off this
    mesh's dynamics, past the chord corrections' reach."""
    from workbench.referee.refinement import warm_start

    warm = warm_start(solution, coarse_problem, transcription.problem)
    z_warm = transcription.initial_vector(warm)
    violation = float(transcription.constraint_violation(z_warm))
    return warm, float(transcription.cost(z_warm)), violation, violation > COARSE_CHORD_REACH


def solve_coarse(
    config: PuppetConfig, transcription, guess, kind: str, index: int, started: float, progress, label: str
):
    """``(coarse, guess)``: the start descended first on ``config.coarse_mesh`` for ``coarse_share`` of its time
    (mesh continuation, see :class:`PuppetConfig`), and that answer read on ``transcription``'s mesh as the solve's
    guess there (:func:`~workbench.referee.refinement.warm_start`: the states included, so the solve there starts
    near its dynamics).  The coarse program is solved as the study solves any (:func:`solve_program`, with
    ``--ipopt-seconds`` its IPOPT stage too), from the start's own guess on the coarse points (the descent
    warm-up's answer ``guess``, if any, resampled onto them).
    ``coarse``: ``solution``, ``stages`` (each solver named with the mesh), ``points``, the warm start's
    ``warm_start_cost`` and ``warm_start_violation`` on ``transcription``'s program, ``offset_seconds`` (when its
    solve began, in seconds after ``started``), and ``feasible_path``, the
    path its solve takes from there: the infeasible one (as the refinement's re-solve) when the warm start is within
    :data:`COARSE_CHORD_REACH` of its dynamics, else the inputs' rollout.  ``(None, guess)`` when the coarse mesh
    is not coarser than ``transcription``'s (then there is nothing to gain)."""
    from workbench.optim.transcription import Transcription

    problem = transcription.problem
    coarse_config = coarse_stage_config(config)
    coarse_setup = build_setup(coarse_config)
    points = coarse_setup.problem.num_points
    if points >= problem.num_points:
        print(f"  {label}: --coarse-mesh has {points} points, not fewer than {problem.num_points}: skipped")
        return None, guess
    coarse_transcription = Transcription(coarse_setup.problem, rollout="discrete")
    if config.descent_steps > 0:  # the warm-up's answer, on the coarse points
        coarse_guess = _resampled_guess(guess, problem.tau, coarse_setup.problem.tau)
    else:
        coarse_guess = start_guess(config, coarse_setup, kind, index)

    def coarse_progress(count, cost, elapsed, stage=None):
        progress(count, cost, elapsed, f"coarse mesh {stage}" if stage else "coarse mesh")

    offset = time.perf_counter() - started
    limit = config.coarse_share * max(1.0, config.time_limit - offset)
    solution, stages = solve_program(
        coarse_config, coarse_transcription, coarse_guess, limit, None if progress is None else coarse_progress
    )
    for entry in stages:
        entry["solver"] = f"{entry['solver']} (coarse mesh, {points} points)"
    print(
        f"  {label}: coarse mesh ({points} points), {solution.status}, cost {solution.initial_cost:.3f} -> "
        f"{solution.cost:.4f} in {solution.iterations} iterations",
        flush=True,
    )
    warm, warm_cost, violation, feasible_path = coarse_warm_start(solution, coarse_setup.problem, transcription)
    coarse = {
        "solution": solution,
        "stages": stages,
        "points": points,
        "warm_start_cost": warm_cost,
        "warm_start_violation": violation,
        "feasible_path": feasible_path,
        "offset_seconds": offset,
    }
    return coarse, warm


def solve_start(config: PuppetConfig, index: int, kind: str) -> dict:
    """One start, in a worker process: build, guess, solve (with ``--adapt-tolerance``: then on the mesh adapted
    to the answer, :func:`adapt_and_resolve`); returns plain data."""
    import dataclasses

    from workbench.optim.solution import InitialGuess
    from workbench.optim.transcription import Transcription

    compile_kernels()  # loads numba's on-disk cache: kept out of the start's time
    setup = build_setup(config)
    transcription = Transcription(setup.problem, rollout="discrete")
    guess = start_guess(config, setup, kind, index)
    label = f"start {index} ({kind})"

    unit = "evaluations" if config.solver in ("snopt", "ipopt") else "iterations"

    def progress(count, cost, elapsed, stage=None):
        name = f"{stage} " if stage else ""
        print(f"  {label}: {name}{count} {unit}, cost {cost:.4f}, {elapsed:.1f} s", flush=True)

    started = time.perf_counter()
    initial_cost = transcription.cost(transcription.initial_vector(guess))
    descent_history, descent_times = [], []
    descent_offset = time.perf_counter() - started
    warm = None
    if config.descent_steps > 0:
        from workbench.optim.descent import descend

        last = [0.0]

        def descent_progress(step, cost, elapsed):
            if elapsed - last[0] >= 10.0:
                last[0] = elapsed
                print(f"  {label}: descent step {step}, cost {cost:.4f}, {elapsed:.1f} s", flush=True)

        try:
            warm = descend(
                setup.problem, guess, max_iterations=config.descent_steps, tolerance=1e-8, progress=descent_progress
            )
        except SolverError as error:  # the forward pass of a stiff start can fail: go on without warm-up
            print(f"  {label}: descent warm-up skipped: {error}", flush=True)
        if warm is not None:
            descent_history, descent_times = list(warm.cost_history), list(warm.cost_history_seconds)
            print(
                f"  {label}: descent warm-up {warm.initial_cost:.3f} -> {warm.cost:.4f} in "
                f"{descent_times[-1]:.1f} s ({warm.iterations} steps)",
                flush=True,
            )
            guess = InitialGuess(x=warm.x, u=warm.u, theta=warm.theta, c=warm.c)
    coarse, original_guess = None, guess
    if config.coarse_mesh != "none":
        coarse, guess = solve_coarse(config, transcription, guess, kind, index, started, progress, label)
    fine_offset = time.perf_counter() - started
    remaining = max(1.0, config.time_limit - fine_offset)
    adapt = config.adapt_tolerance > 0
    first_limit = config.adapt_after * remaining if adapt else remaining
    # The first mesh's share of the iterations too: an iteration cap ends the quick runs, not the time.
    first_config = (
        dataclasses.replace(config, max_iterations=max(1, int(np.ceil(config.adapt_after * config.max_iterations))))
        if adapt
        else config
    )
    feasible_path = None if coarse is None else coarse["feasible_path"]
    solution, stages = solve_program(first_config, transcription, guess, first_limit, progress, feasible_path)
    iterations = solution.iterations
    if coarse is not None:
        stages = coarse["stages"] + stages
        iterations += coarse["solution"].iterations
    adaptation = None
    if adapt:
        first_tau = setup.problem.tau
        solution, setup, finer, adaptation = adapt_and_resolve(
            config, setup, solution, config.time_limit - (time.perf_counter() - started), progress
        )
        transcription = finer or transcription
        print(f"  {label}: {adaptation_line(adaptation)}", flush=True)
        original_guess = _resampled_guess(original_guess, first_tau, setup.problem.tau)
    seconds = time.perf_counter() - started
    print(
        f"  {label}: done, {solution.status}, cost {solution.initial_cost:.3f} -> {solution.cost:.4f} "
        f"in {seconds:.1f} s",
        flush=True,
    )
    record = {
        "index": index,
        "kind": kind,
        "initial_cost": initial_cost,
        "descent_cost_history": descent_history,
        # Fig. 6's seconds: each stage's own stamps moved to the start's clock (its build and guess excluded).
        "descent_cost_history_seconds": [descent_offset + stamp for stamp in descent_times],
        "descent_seconds": descent_times[-1] if descent_times else 0.0,
        "transcription_initial_cost": solution.initial_cost,
        "transcription_final_cost": solution.cost,
        "iterations": iterations,
        "seconds": seconds,
        "solve_seconds": solution.solve_seconds,
        "status": solution.status,
        "success": solution.success,
        "message": solution.message,
        "max_constraint_violation": solution.max_constraint_violation,
        "cost_history": solution.cost_history,
        "cost_history_seconds": [fine_offset + stamp for stamp in solution.cost_history_seconds],
        "stages": stages,
        "coarse_cost_history": [] if coarse is None else list(coarse["solution"].cost_history),
        "coarse_cost_history_seconds": (
            []
            if coarse is None
            else [coarse["offset_seconds"] + stamp for stamp in coarse["solution"].cost_history_seconds]
        ),
        "coarse_points": None if coarse is None else coarse["points"],
        "coarse_warm_start_cost": None if coarse is None else coarse["warm_start_cost"],
        "coarse_warm_start_violation": None if coarse is None else coarse["warm_start_violation"],
    }
    # The start's answer is the better of the two stages (both TrackingSolutions), and the summary says
    # which: a time-limited interior-point solve can end above the feasible point it started from.
    final, source = (
        (warm, "descent warm-up") if warm is not None and warm.cost < solution.cost else (solution, "transcription")
    )
    record.update(
        solution=final,  # a TrackingSolution: numpy arrays and numbers, so it pickles back to the parent
        final_source=source,
        final_cost=final.cost,
        cost_terms=final.cost_terms,
        x=final.x,
        u=final.u,
        v=final.v,
        w=final.w,
        theta=final.theta,
        c=final.c,
        target=final.target,
    )
    record["M"], record["z"] = setup.problem.output_warp.split(record["c"])
    record["tau"] = setup.problem.tau
    record["num_points"] = setup.problem.num_points
    if adaptation is not None:
        record["mesh_adaptation"] = adaptation
    record["fonc_residual"], record["fonc_residual_backward"] = first_order_residual(
        transcription, final, original_guess, label
    )
    record["kkt_residual"] = kkt_residual(transcription, final)
    return record


def kkt_residual(transcription, solution) -> dict:
    """The answer's full-space KKT residual (:meth:`~workbench.optim.gauss_newton.GaussNewtonSQP.kkt_residual`:
    least-squares multipliers, IPOPT's scaling; the issue's convergence test is ``scaled <= 1e-6``)."""
    from workbench.optim.solution import InitialGuess

    z = transcription.initial_vector(InitialGuess(x=solution.x, u=solution.u, theta=solution.theta, c=solution.c))
    return transcription.gauss_newton().kkt_residual(z)


def first_order_residual(transcription, solution, guess, label: str) -> tuple[float | None, float | None]:
    """``(fitted, backward)``: the FONC residual of ``solution`` on its own scheme, relative to the start's guess,
    with the costates fitted to every condition at once and with them integrated backward (None if a rollout fails).

    ``fitted`` (the summary's ``fonc_residual``) is :meth:`~workbench.optim.gauss_newton.GaussNewtonSQP.
    fitted_first_order_residual`: the costates are the least-squares ones over the costate equation and the
    gradient's conditions together, and the residual is all they leave.  ``backward`` (``fonc_residual_backward``)
    is :meth:`~workbench.optim.gauss_newton.GaussNewtonSQP.first_order_residual` (on the trapezoid equal to the
    paper's costate residual, tests/test_hermite_simpson.py), which solves the costate equation exactly, backward
    from ``lambda(T) = 0``: along the puppet's answers, unstable open loop (growth e^(8 t)-e^(12 t)), that solve
    multiplies what the answer misses by ~e^(12 * 6) and the ratio was 1e11-1e15 at every answer so far, converged
    or not; it is kept for the record.  Relative to the start's own guess: the identity guess (zero input, the puppet
    hanging still) has a near-zero gradient, which made the ratio meaningless (9800 on the default run).
    """
    from workbench.optim.solution import InitialGuess

    engine = transcription.gauss_newton()
    # The answer at its own states (feasible to the solver's tolerance), not rolled out again: its motion is
    # unstable open loop (growth 2-8 /s), and a rollout's roundoff grown over 6 s made another trajectory
    # (measured: a ratio of 6e12 instead of 1e3 on the best start).
    answer = transcription.initial_vector(InitialGuess(x=solution.x, u=solution.u, theta=solution.theta, c=solution.c))
    start = engine.rollout(transcription.initial_vector(guess))
    if not np.all(np.isfinite(answer)) or start is None:
        print(f"  {label}: fonc_residual not computed: the rollout of its inputs failed", flush=True)
        return None, None
    values = []
    for name, measure in (
        ("fonc_residual", engine.fitted_first_order_residual),
        ("fonc_residual_backward", engine.first_order_residual),
    ):
        try:
            values.append(float(measure(answer, start)))
        except (RuntimeError, ValueError, ArithmeticError, SolverError) as error:
            # A diagnostic's own failure (a factorisation that broke down, measured once on a bench answer) is
            # reported and recorded as None; it does not turn the start's answer into a failure.
            print(f"  {label}: {name} not computed: {type(error).__name__}: {error}", flush=True)
            values.append(None)
    return values[0], values[1]


#: The re-simulations and rates of a start's referee entries (with ``cost_scale``, ``output_scale``,
#: ``faithfulness_warning`` and ``referee_seconds``; the best start's also at the top level of the summary).
REFEREE_KEYS = (
    "resim_open_loop",
    "resim_windowed",
    "resim_closed_loop",
    "resim_closed_loop_perturbed",
    "resim_closed_loop_k1_plus_5pct",
    "resim_closed_loop_k1_minus_5pct",
    "growth_rate",
    "feedback_ratio",
)
REFEREE_EXTRAS = (
    "cost_scale",
    "output_scale",
    "faithfulness_warning",
    "referee_seconds",
    "plant_check_seconds",
    "referee_error",
)


#: The refinement's re-solve starts from the interpolated states (the infeasible path) when their defects on the
#: finer mesh are at most this, else from the inputs' rollout (the feasible path).  Between the measured cases:
#: the default mesh's answer is 0.0057 off there and the chord corrections close it in 26 iterations; the quick
#: 31-knot trapezoid's is 3.2 off and still 0.84 off after 60.  2.0 (0.1 before) since a
#: converged answer (R_u 0.1, 813 points, 360 s a start) read on the 1,625 points was 0.12 off: from its rollout
#: (11.87) the feasible path ended at 4.51 in 370 s, against the answer's 1.4232 (measured, 2026-12-24).  Not
#: COARSE_CHORD_REACH's 4.0: the quick trapezoid's 3.2 must take the feasible path.
REFINE_CHORD_REACH = 2.0
#: the re-solve's answer is a result (its cost comparable with the coarse one's) only this near the finer dynamics
REFINE_FEASIBLE = 1e-6


def refine_start(config: PuppetConfig, solution) -> dict:
    """The best answer re-solved on the mesh twice as fine, in a worker: the refinement table's row.

    The answer is read between its points as its scheme reads it and sampled on the finer mesh
    (:func:`~workbench.referee.refinement.warm_start`, states included): ``warm_start_cost`` and
    ``warm_start_violation`` are that point's (its defects on the finer mesh: the coarse scheme's local
    error), ``rolled_out_cost`` its inputs' cost rolled out by the finer scheme.  The re-solve starts from the
    interpolated states, without the rollout (an infeasible-path SQP): the answers are unstable open loop, so
    a rollout of their inputs is another motion (measured: 6.74 against the answer's 3.01, and the feasible
    path re-solved from there only to 5.42 in 119 s).  Only when the interpolated states are more than
    :data:`REFINE_CHORD_REACH` off the finer dynamics (the quick program's) does it take the feasible path
    from the rollout instead; ``path`` says which.  ``cost`` is the re-solve's after the start's time limit.
    """
    from workbench.optim.transcription import Transcription
    from workbench.referee.refinement import warm_start

    compile_kernels()
    mesh = answer_mesh(config, solution)
    coarse, fine = build_setup(config, mesh=mesh), build_setup(config, refined=True, mesh=mesh)
    started = time.perf_counter()
    transcription = Transcription(fine.problem, rollout="discrete")
    guess = warm_start(solution, coarse.problem, fine.problem)
    z0 = transcription.initial_vector(guess)
    rolled = transcription.gauss_newton().rollout(z0)

    def resolve(feasible_path: bool, seconds: float):
        return solve_program(config, transcription, guess, seconds, feasible_path=feasible_path)[0]

    warm_violation = float(transcription.constraint_violation(z0))
    # Too far off the finer defects for the chord corrections to pull in (the quick 31-knot trapezoid's are 3.2
    # there and were still 0.84 off after its 60 iterations, measured): straight to the feasible path.
    feasible_first = warm_violation > REFINE_CHORD_REACH
    refined = resolve(feasible_first, config.time_limit)
    if feasible_first:
        path = f"feasible (the interpolated states are off the finer dynamics by {warm_violation:.1e})"
    else:
        path = "infeasible (from the interpolated states)"
    if refined.max_constraint_violation > REFINE_FEASIBLE and not feasible_first:
        # Too far off the finer defects for the chord corrections (measured on the quick 31-knot trapezoid: its
        # defects 3.2 there): the feasible path from the inputs' rollout, in the time left.
        remaining = max(1.0, config.time_limit - (time.perf_counter() - started))
        path = f"feasible (the infeasible path ended {refined.status}, off the dynamics by {refined.max_constraint_violation:.1e})"
        fallback = resolve(True, remaining)
        if fallback.max_constraint_violation <= refined.max_constraint_violation:
            refined = fallback
        else:  # e.g. 1 s left: no step taken, the interpolated states returned (1.5e-2 off, measured)
            path = (
                f"infeasible (from the interpolated states; it ended {refined.status}, off the dynamics by "
                f"{refined.max_constraint_violation:.1e}, and the feasible path in the {remaining:.0f} s left ended "
                f"farther off, {fallback.max_constraint_violation:.1e})"
            )
    warm_cost = float(transcription.cost(z0))
    row = {
        "num_knots": fine.problem.num_knots,
        "num_points": fine.problem.num_points,
        "warm_start_cost": warm_cost,
        "warm_start_violation": warm_violation,
        "rolled_out_cost": float("nan") if rolled is None else float(transcription.cost(rolled)),
        "cost": float(refined.cost),
        "status": str(refined.status),
        "iterations": refined.iterations,
        "seconds": time.perf_counter() - started,
        "max_constraint_violation": float(refined.max_constraint_violation),
        "path": path,
    }
    off = row["max_constraint_violation"] > REFINE_FEASIBLE
    print(
        f"  refinement: {row['num_points']} points, the answer there costs {warm_cost:.4f} (defects "
        f"{row['warm_start_violation']:.1e}; its inputs rolled out {row['rolled_out_cost']:.4f}), re-solved "
        f"{row['cost']:.4f} ({row['status']}, {row['seconds']:.0f} s"
        + (f"; off the dynamics by {row['max_constraint_violation']:.1e}: not a result)" if off else ")"),
        flush=True,
    )
    return row


def referee_start(config: PuppetConfig, index: int, kind: str, solution, part: str = "core") -> dict:
    """One start's answer re-simulated on the referee, in a worker process: the summary entries and their time.

    ``part="core"``: :func:`~workbench.referee.report.referee_report`'s open-loop, windowed and closed-loop
    runs, with the verdict ``faithfulness_warning`` (the line, or None) and ``referee_seconds``, its wall
    time, kept apart from the start's solve ``seconds``.  ``part="plant"``: only the plant checks (the closed
    loop from a perturbed start and with ``k1`` +-5 %), with ``plant_check_seconds``: the study runs them on
    the best answer alone, once it is known (three more closed loops per start were ~50 s each, which put
    the study over 10 minutes).  A failure is reported in ``referee_error``.
    """
    from workbench.referee.report import faithfulness_warning, referee_report

    compile_kernels()  # the linearisation along the answer uses the marionette's kernels: from numba's cache
    setup = answer_setup(config, solution)
    started = time.perf_counter()
    plant = part == "plant"
    try:
        report = referee_report(setup.problem, solution, plant_checks=plant, keep_closed_loop=not plant, core=not plant)
    except Exception as error:  # noqa: BLE001 - the referee's verdict is reported, the study goes on
        seconds = time.perf_counter() - started
        print(f"  start {index} ({kind}): referee failed after {seconds:.1f} s: {error}", flush=True)
        return {"referee_error": f"{type(error).__name__}: {error}", "referee_seconds": seconds}
    seconds = time.perf_counter() - started
    report.pop("interpolation", None)  # the same for every start: the summary states it once
    if plant:
        print(f"  start {index} ({kind}): plant checks {seconds:.1f} s", flush=True)
        report["plant_check_seconds"] = seconds
        return report
    print(f"  start {index} ({kind}): referee {seconds:.1f} s: {referee_numbers(report)}", flush=True)
    report["faithfulness_warning"] = faithfulness_warning(report, f"puppet: start {index} ({kind})", marionette=True)
    report["referee_seconds"] = seconds
    return report


def _mm(value: float) -> str:
    return f"{1e3 * value:.3g} mm" if np.isfinite(value) else "inf"


def referee_numbers(report: dict) -> str:
    """The three re-simulations of one answer in one line: cost (relative error), drift RMS / max, and more."""
    parts = []
    for key, name in (
        ("resim_open_loop", "open loop"),
        ("resim_windowed", "windowed"),
        ("resim_closed_loop", "closed loop"),
    ):
        entry = report.get(key)
        if entry is None:
            continue
        text = (
            f"{name} cost {entry['cost']:.4g} ({entry['cost_relative_error']:.2%} off), "
            f"drift {_mm(entry['rms_drift'])} RMS / {_mm(entry['max_drift'])} max"
        )
        if key == "resim_open_loop" and report.get("growth_rate") is not None:
            text += f", growth {report['growth_rate']:.3g} /s"
        if key == "resim_closed_loop" and report.get("feedback_ratio") is not None:
            text += f", feedback {report['feedback_ratio']:.1%}"
        parts.append(text)
    return "; ".join(parts)


def peak_speeds(answer: dict) -> dict:
    """The best answer's peaks in system time: joint speeds (the nine joint angles' rates, rad/s; the root's two
    translations excluded), handle speeds ``|u|`` (m/s, the servo bound ``--u-max``-style 3 m/s) and handle
    accelerations ``|du/dt|`` (m/s^2, by differences between the points: ``t = w(tau)``)."""
    x, u, t = np.asarray(answer["x"]), np.asarray(answer["u"]), np.asarray(answer["w"])
    joint_rates = x[:, NUM_Q + 2 : 2 * NUM_Q]
    acceleration = np.diff(u, axis=0) / np.diff(t)[:, None]
    return {
        "peak_joint_speed": float(np.max(np.abs(joint_rates))),
        "peak_handle_speed": float(np.max(np.abs(u))),
        "peak_handle_acceleration": float(np.max(np.abs(acceleration))),
    }


def check_answer(config: PuppetConfig, setup, best: dict):
    """``(fonc_residual or None, tracking_error)`` of the best start's answer; prints the reach report."""
    from workbench.puppet.problem import REACH_TOLERANCE, START_TRANSIENT, figure_height, tracking_error

    fonc = best.get("fonc_residual")  # computed in the start's worker, on its own scheme (first_order_residual)
    puppet_points = np.array([setup.system.points(xk[:NUM_Q]) for xk in best["x"]]).reshape(-1, 10, 2)
    height = figure_height(np.asarray(setup.system.points(setup.x0[:NUM_Q])).reshape(1, 10, 2))
    error = tracking_error(puppet_points, np.asarray(best["target"]).reshape(-1, 10, 2), best["tau"], height)
    print(
        f"puppet: the best answer's points end {error['rms']:.3f} m RMS from the warped dancer's "
        f"({error['relative_rms']:.0%} of the puppet's height), at worst {error['max']:.3f} m "
        f"({error['worst_point']} at {error['worst_time']:.2f} s); from {START_TRANSIENT:g} s on "
        f"{error['rms_after_start']:.3f} m RMS (the first {START_TRANSIENT:g} s hold {error['start_share']:.0%} of "
        "the squared error)",
        flush=True,
    )
    if not error["reachable"]:
        print(
            f"puppet: warning: the puppet does not reach the dancer: even after the output warp her points are "
            f"{error['rms']:.3f} m RMS ({error['relative_rms']:.0%} of the puppet's height, beyond the "
            f"{REACH_TOLERANCE:.0%} it should manage) from the puppet's, at worst {error['max']:.3f} m "
            f"({error['worst_point']} at {error['worst_time']:.2f} s); the best start ended '{best['status']}'",
            flush=True,
        )
    return fonc, error


def run(config: PuppetConfig, out) -> dict:
    """Solve every start, keep the best, write the figures, ``puppet.html`` and ``summary.json`` into ``out``."""
    started = time.perf_counter()
    validate_config(config)
    check_output_folder(out)
    setup = build_setup(config)  # validates the clip, span and weights before any work
    compile_seconds = compile_kernels()
    jobs = [(i, "random") for i in range(config.starts)] + [(config.starts, "dtw")]
    workers = config.workers or min(len(jobs), os.cpu_count() or 1)
    print(
        f"puppet: {len(jobs)} starts ({config.starts} random + 1 DTW) on {workers} processes, "
        f"{setup.problem.num_knots} knots ({setup.problem.num_points} points, {config.scheme}) over "
        f"{config.seconds} s of {setup.source}",
        flush=True,
    )
    results: list[dict] = [{} for _ in jobs]
    # One thread per worker process: the starts already fill the cores, and IPOPT's linear solver (SPRAL)
    # sums in a thread-dependent order, so a seed gives the same numbers only single-threaded.
    os.environ["OMP_NUM_THREADS"] = "1"
    referee_wall = 0.0
    with process_pool(workers) as pool:
        solves = {pool.submit(solve_start, config, i, kind): (i, kind) for i, kind in jobs}
        referees = {}
        # Every solve is queued before any re-simulation, so the referee never delays a solve; a start's
        # re-simulations are queued as soon as it is solved and run beside the solves still going.
        for future in as_completed(solves):
            i, kind = solves[future]
            try:
                results[i] = future.result()
            except Exception as error:  # noqa: BLE001 - a failed start is reported; the others go on
                results[i] = {
                    "index": i,
                    "kind": kind,
                    "status": f"failed: {type(error).__name__}",
                    "message": str(error),
                    "final_cost": float("inf"),
                    "success": False,
                }
                continue
            if config.referee and _usable(results[i]):
                referees[pool.submit(referee_start, config, i, kind, results[i]["solution"])] = i
        usable = [r for r in results if _usable(r)]
        if not usable:
            raise WorkbenchError("every start failed: " + "; ".join(r["message"] for r in results))
        best = min(usable, key=lambda r: r["final_cost"])
        solved = time.perf_counter()
        refinement_future = pool.submit(refine_start, config, best["solution"]) if config.refine else None
        if config.referee and config.plant_checks:
            plant = pool.submit(referee_start, config, best["index"], best["kind"], best["solution"], "plant")
            referees[plant] = best["index"]
        if config.referee:
            for future in as_completed(referees):
                i = referees[future]
                try:
                    results[i].update(future.result())
                except Exception as error:  # noqa: BLE001 - a worker lost: reported like a failed referee
                    results[i]["referee_error"] = f"{type(error).__name__}: {error}"
            referee_wall = time.perf_counter() - solved
            if config.plant_checks and "referee_error" not in best:
                from workbench.referee.report import faithfulness_warning

                best["faithfulness_warning"] = faithfulness_warning(
                    best, f"puppet: start {best['index']} ({best['kind']})", marionette=True
                )
        refinement = None
        if refinement_future is not None:
            try:
                refinement = refinement_future.result()
            except Exception as error:  # noqa: BLE001 - reported, the study goes on
                refinement = {"error": f"{type(error).__name__}: {error}"}
            refinement = {
                "coarse": {
                    "num_knots": answer_mesh(config, best["solution"]).size,
                    "num_points": best["num_points"],
                    "cost": best["final_cost"],
                    "status": str(best["status"]),
                },
                "fine": refinement,
                # None when the re-solve is off the finer dynamics: the cost of such a point is not the
                # finer program's (a 0-iteration fallback once returned the interpolated states, 1.5e-2 off).
                "relative_change": (
                    abs(refinement["cost"] - best["final_cost"]) / abs(best["final_cost"])
                    if "cost" in refinement and refinement["max_constraint_violation"] <= REFINE_FEASIBLE
                    else None
                ),
            }
    # The best start's closed loop as its referee ran it, for puppet.html and Fig. 7 (not a summary entry).
    closed_loop = best.pop("closed_loop_states", None)
    for record in results:
        record.pop("closed_loop_states", None)
    if config.referee and closed_loop is None:
        print("puppet: the closed loop's states were not recorded: the figures show the answer", flush=True)
    bijective = bool(abs(np.linalg.det(best["M"])) > 1e-9)
    if closed_loop is not None and not np.all(np.isfinite(closed_loop["x"])):
        print(
            f"puppet: the closed loop stopped early ({closed_loop['message']}): the figures show the answer", flush=True
        )
        closed_loop = None

    fonc, error = check_answer(config, setup, best)

    keys = (
        "index",
        "kind",
        "initial_cost",
        "final_cost",
        "cost_terms",
        "iterations",
        "seconds",
        "status",
        "success",
        "message",
        "M",
        "z",
        "max_constraint_violation",
        "descent_seconds",
        "transcription_initial_cost",
        "transcription_final_cost",
        "final_source",
        "fonc_residual",
        "fonc_residual_backward",
        "kkt_residual",
        "stages",
        "num_points",
        "mesh_adaptation",
        "coarse_points",
        "coarse_warm_start_cost",
        "coarse_warm_start_violation",
    )
    referee_keys = (*REFEREE_KEYS, *REFEREE_EXTRAS) if config.referee else ()
    summary = {
        "starts": [{k: r.get(k) for k in keys} | {k: r[k] for k in referee_keys if k in r} for r in results],
        "best_start": best["index"],
        "best_final_cost": best["final_cost"],
        # The best answer on the default mesh and re-solved on one twice as fine (None without --refine).
        "refinement": refinement,
        # The solves' own wall times (warm-up included), the referee's apart (referee_seconds, referee_wall_seconds).
        "max_start_seconds": max(r.get("seconds", 0.0) for r in results),
        "time_warp_strictly_increasing": bool(np.all(np.diff(best["w"]) > 0)),
        "affine_map_nonsingular": bijective,
        "fonc_residual": fonc,
        "fonc_residual_backward": best.get("fonc_residual_backward"),
        "kkt_residual": best.get("kkt_residual"),
        "tracking_error": error,
        **peak_speeds(best),
        "scheme": config.scheme,
        "num_knots": setup.problem.num_knots,
        "num_points": setup.problem.num_points,
        "reference": setup.source,
        "asf": setup.asf,
        "acknowledgement": setup.acknowledgement,
        "settings": {
            **{k: v for k, v in asdict(config).items() if k != "weights"},
            "weights": asdict(config.weights),
            "dancer_scale": setup.scale,
            "dancer_shift": setup.shift,
        },
    }
    summary["kernel_compile_seconds"] = compile_seconds
    # The answers as data (solution.npz), and what is assumed between their knots.
    from workbench.referee.report import save_answers
    from workbench.referee.trajectory import interpolation_of

    labels = [f"start_{r['index']}_{r['kind']}" for r in usable]
    interpolation = interpolation_of(setup.problem.scheme.input_interpolation)
    summary.update(interpolation=interpolation, solution_file="solution.npz", solution_labels=labels)
    if config.referee:
        # The best start's verdict, its keys directly at the top level (each start's in "starts").
        summary.update({k: best[k] for k in (*REFEREE_KEYS, *REFEREE_EXTRAS) if k in best})
        summary["referee_answer"] = f"start_{best['index']}_{best['kind']}"
        summary["referee_wall_seconds"] = referee_wall
        warnings = []
        if "referee_error" in best:
            warnings.append(f"puppet: warning: the referee failed on the best start: {best['referee_error']}")
        else:
            print(f"puppet: referee, best start {best['index']}: {referee_numbers(best)}", flush=True)
            if best.get("faithfulness_warning"):
                warnings.append(best["faithfulness_warning"])
        for line in warnings:  # on stderr, as every study's referee warning (workbench.referee.report.refereed)
            print(line, file=sys.stderr, flush=True)
        summary["referee_warnings"] = warnings
    with study_output_dir(out, "puppet") as folder:
        from workbench.plots import puppet as puppet_plot

        save_answers(folder / "solution.npz", [r["solution"] for r in usable], labels, interpolation)
        simulated = None if closed_loop is None else closed_loop["x"]
        summary["figures_puppet"] = "answer" if simulated is None else "resim_closed_loop"
        puppet_plot.plot_cost_histories(folder / "fig6.png", results)
        puppet_plot.plot_best_frames(folder / "fig7.png", setup, best, simulated=simulated)
        puppet_plot.plot_affine_frames_figure(folder / "fig8.png", usable, best)
        from workbench.plots.meshcat_marionette import record_marionette_html

        target_points = best["target"].reshape(-1, 10, 2)
        optimised = best["x"]
        if simulated is None:
            caption = "Puppet (solid): the optimiser's answer, imitating the output-warped dancer (translucent)"
            shown, ghost = optimised, None
        else:
            caption = (
                "Puppet (solid): the answer under TVLQR feedback on the referee (Drake's multibody marionette); "
                "faint: the optimiser's own trajectory; translucent: the output-warped dancer"
            )
            shown, ghost = simulated, optimised
        caption += "; in reference time."
        if setup.acknowledgement:
            caption += " " + setup.acknowledgement
        record_marionette_html(
            folder / "puppet.html",
            best["tau"],
            shown[:, :NUM_Q],
            shown[:, 2 * NUM_Q : 2 * NUM_Q + NUM_P],
            reference_points=target_points,
            caption=caption,
            system=setup.system,
            reference_offset=(0.6, 0.0),
            ghost_q_traj=None if ghost is None else ghost[:, :NUM_Q],
            ghost_p_traj=None if ghost is None else ghost[:, 2 * NUM_Q : 2 * NUM_Q + NUM_P],
        )
        summary["total_seconds"] = time.perf_counter() - started
        write_json(folder / "summary.json", summary)
    return summary


def _usable(record: dict) -> bool:
    """A start with an answer: solved to a finite cost (a failed start has neither)."""
    return bool(np.isfinite(record.get("final_cost", np.inf)) and "solution" in record)


def report(summary: dict, out) -> str:
    best = summary["starts"][summary["best_start"]]
    return (
        f"puppet: best start {summary['best_start']}: cost {best['initial_cost']:.3f} -> {best['final_cost']:.4f}; "
        f"total {summary['total_seconds']:.0f} s -> {out}"
    )


def main(argv=None) -> int:
    return study_main("studies.puppet", PuppetConfig, run, argv, report=report, description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
