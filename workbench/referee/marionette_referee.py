"""The marionette's referee: Drake's ``Simulator`` on the ``MultibodyPlant`` parsed from its SDF.

It shares no dynamics code with the optimiser's closed-form model
(:class:`workbench.marionette.system.Marionette`): the masses, rods, joints, damping and gravity
are Drake's own multibody dynamics of ``sdf/marionette.sdf``.  Only the four strings, which SDF
cannot express, are added, by a small ``LeafSystem`` (:class:`StringForceSystem`) that reads the
world poses of the string frames ``string_mI_pJ`` from the plant's body-poses output port and
returns ``U = k1 exp(k2 (|rho_i - p_j|^2 - l_ij^2))``'s force ``-2 k1 k2 exp(...) (rho_i - p_j)``
on each frame's point as an ``ExternallyAppliedSpatialForce`` into the plant's applied
spatial-force input port.  The string ends ``p`` (8,) are the state of a Drake ``Integrator``
driven by the handle velocities ``u = dp/dt`` (8,), and ``u`` comes from a
:class:`HandleDriver` that calls a Python function ``controller(t, x)`` of the time and the
whole state (open loop: the answer's ``u`` at the reference time of ``t``; closed loop: plus a
feedback).  Diagram::

    plant --body poses--> strings --spatial forces--> plant
    handles (Integrator, state p) --p--> strings, driver
    plant --state--> driver --u--> handles

The integrator is Drake's error-controlled ``runge_kutta5`` (Dormand-Prince 5(4)) at target
accuracy ``1e-10`` by default (``radau3``, ``runge_kutta3``, ``bogacki_shampine3`` ... by name):
measured against the closed-form model integrated by scipy's DOP853 at ``rtol 1e-12``, the
simulated points agree to 2e-10 m over 1 s of passive and driven motion (docs/referee.md,
``tests/test_referee_marionette.py``).

States are in the workbench's order, ``x = (q (11,), nu (11,), p (8,))``
(:mod:`workbench.marionette.model`); :attr:`MarionetteReferee.q_index` and ``v_index`` map them
to Drake's.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.systems.framework import LeafSystem

from workbench.errors import InputError, ModelError, SolverError
from workbench.marionette.body_plan import NUM_POINTS, STRINGS
from workbench.marionette.model import (
    DEFAULT_MARIONETTE_SDF,
    MarionetteParameters,
    load_marionette_parameters,
    load_marionette_plant,
    marionette_body_name,
)
from workbench.systems.base import check_finite, format_vector

__all__ = [
    "MarionetteReferee",
    "StringForceSystem",
    "HandleDriver",
    "RefereeRun",
    "REFEREE_INTEGRATOR",
    "REFEREE_ACCURACY",
    "marionette_start_perturbation",
    "with_string_constant",
]

#: The referee's default integrator (Drake's name) and target accuracy.
REFEREE_INTEGRATOR = "runge_kutta5"
REFEREE_ACCURACY = 1e-10

_NUM_Q = 11
_NUM_P = 8


def _in_world(pose, homogeneous: np.ndarray) -> np.ndarray:
    """``X_WB p_B`` (3,) for a body pose and a point's homogeneous coordinates ``(p_B, 1)`` (4,).

    The pose's 3 x 4 matrix times the point: one pybind call and one numpy product, where
    ``RigidTransform.multiply``'s shape-matching wrapper took 9 us a call (profiled: 13 s of a start's 79 s
    referee, in the string forces' 186,480 evaluations).
    """
    return pose.GetAsMatrix34() @ homogeneous


class StringForceSystem(LeafSystem):
    """The four exponential strings as forces on the plant: ``body_poses`` and ``p`` (8,) in, spatial forces out.

    Input ports: ``body_poses`` (the plant's ``get_body_poses_output_port()``) and ``p`` (8,) the
    string ends ``(p1x, p1z, ..., p4x, p4z)`` [m].  Output port ``forces``: one
    ``ExternallyAppliedSpatialForce`` per string, at the string frame's point on its body,
    ``F = -s delta`` with ``delta = rho_i - p_j`` (in the x-z plane), ``s = 2 k1 k2 exp(k2 (|delta|^2 - l^2))``.
    The constants are ``parameters.k1``, ``k2`` and ``rest_lengths``; the attachment points are the
    SDF's frames ``string_mI_pJ``.
    """

    def __init__(self, plant, parameters: MarionetteParameters):
        from pydrake.common.value import AbstractValue
        from pydrake.multibody.math import SpatialForce
        from pydrake.multibody.plant import ExternallyAppliedSpatialForce
        from pydrake.multibody.tree import BodyIndex

        super().__init__()
        self.k1 = float(parameters.k1)
        self.k2 = float(parameters.k2)
        self.rest2 = [float(v) for v in np.asarray(parameters.rest_lengths, float) ** 2]
        self.bodies, self.points_B, self.ends = [], [], []
        for k, j in STRINGS:
            frame = plant.GetFrameByName(f"string_m{k + 1}_p{j + 1}")
            self.bodies.append(int(frame.body().index()))
            self.points_B.append(np.asarray(frame.GetFixedPoseInBodyFrame().translation(), float))
            self.ends.append(j)
        self.poses_port = self.DeclareAbstractInputPort("body_poses", plant.get_body_poses_output_port().Allocate())
        self.p_port = self.DeclareVectorInputPort("p", _NUM_P)
        self._points_B_homogeneous = [np.append(point, 1.0) for point in self.points_B]
        self._spatial_force = SpatialForce
        self._zero = np.zeros(3)
        self._applied = []
        for body, point in zip(self.bodies, self.points_B):
            item = ExternallyAppliedSpatialForce()
            item.body_index = BodyIndex(body)
            item.p_BoBq_B = point  # type: ignore[assignment]  # the stub's type is too narrow
            self._applied.append(item)
        self.DeclareAbstractOutputPort(
            "forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self._calc
        )

    def string_forces(self, poses, p) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """``(points rho, forces)``, four 3-vectors each in world [m, N], for body ``poses`` and ends ``p`` (8,)."""
        rhos, forces = [], []
        k1k2, k2 = 2.0 * self.k1 * self.k2, self.k2
        for body, point, j, rest2 in zip(self.bodies, self._points_B_homogeneous, self.ends, self.rest2):
            rho = _in_world(poses[body], point)
            dx = float(rho[0]) - float(p[2 * j])
            dz = float(rho[2]) - float(p[2 * j + 1])
            s = k1k2 * math.exp(k2 * (dx * dx + dz * dz - rest2))
            rhos.append(rho)
            forces.append(np.array([-s * dx, 0.0, -s * dz]))
        return rhos, forces

    def _calc(self, context, output):
        _, forces = self.string_forces(self.poses_port.Eval(context), self.p_port.Eval(context))
        for item, force in zip(self._applied, forces):
            item.F_Bq_W = self._spatial_force(self._zero, force)
        output.set_value(self._applied)


class HandleDriver(LeafSystem):
    """The handle velocities ``u`` (8,) = ``controller(t, x)``, ``x = (q, nu, p)`` (30,) in the workbench's order.

    Input ports ``plant_state`` (22,) (Drake's order) and ``p`` (8,); output ``u`` (8,).
    ``controller`` is an attribute, replaced between runs.
    """

    def __init__(self, q_index: np.ndarray, v_index: np.ndarray):
        super().__init__()
        self.q_index = np.asarray(q_index)
        self.v_index = np.asarray(v_index) + _NUM_Q
        self.controller: Callable[[float, np.ndarray], np.ndarray] = lambda t, x: np.zeros(_NUM_P)
        self.state_port = self.DeclareVectorInputPort("plant_state", 2 * _NUM_Q)
        self.p_port = self.DeclareVectorInputPort("p", _NUM_P)
        self.DeclareVectorOutputPort("u", _NUM_P, self._calc)

    def state(self, context) -> np.ndarray:
        """``x`` (30,) in the workbench's order from the driver's inputs."""
        s = np.asarray(self.state_port.Eval(context))
        return np.concatenate([s[self.q_index], s[self.v_index], np.asarray(self.p_port.Eval(context))])

    def _calc(self, context, output):
        output.SetFromVector(np.asarray(self.controller(context.get_time(), self.state(context)), float))


@dataclass(frozen=True)
class RefereeRun:
    """One run of the referee: ``times`` (K,) s, ``states`` (K, 30), ``points`` (K, 10, 2) m (from the plant).

    ``steps`` and ``derivative_evaluations`` are the integrator's counts for the run,
    ``wall_seconds`` its time.
    """

    times: np.ndarray
    states: np.ndarray
    points: np.ndarray
    steps: int
    derivative_evaluations: int
    wall_seconds: float


class MarionetteReferee:
    """Drake's multibody marionette in a ``Simulator`` (see the module docstring).

    ``sdf``: the marionette's SDF (default: ``parameters.source``, else the project's).  ``parameters``:
    the strings' constants ``k1``, ``k2``, ``rest_lengths`` the :class:`StringForceSystem` applies
    (default: the SDF's); its other fields must be the SDF's (the plant is the file: masses, rods,
    damping and gravity are changed there), else :class:`InputError`.  ``integrator``: a Drake
    integration scheme name (``pydrake.systems.analysis.GetIntegrationSchemes()``), error-controlled;
    ``accuracy``: its target accuracy; ``max_step`` [s] the largest step it may take.
    """

    def __init__(
        self,
        parameters: MarionetteParameters | None = None,
        sdf=None,
        integrator: str = REFEREE_INTEGRATOR,
        accuracy: float = REFEREE_ACCURACY,
        max_step: float = 0.01,
    ):
        from pydrake.systems.analysis import GetIntegrationSchemes, ResetIntegratorFromFlags, Simulator
        from pydrake.systems.framework import DiagramBuilder
        from pydrake.systems.primitives import Integrator

        if integrator not in GetIntegrationSchemes():
            raise InputError(
                f"integrator {integrator!r} is not a Drake scheme; choose one of {GetIntegrationSchemes()}"
            )
        if integrator in ("explicit_euler", "semi_explicit_euler", "runge_kutta2"):
            raise InputError(f"integrator {integrator!r} has no error control; the referee needs one")
        if not (np.isfinite(accuracy) and 0 < accuracy < 1):
            raise InputError(f"accuracy must lie in (0, 1), got {accuracy}")
        if not (np.isfinite(max_step) and max_step > 0):
            raise InputError(f"max_step must be > 0, got {max_step}")
        path = (
            Path(sdf) if sdf is not None else (parameters.source if parameters is not None else DEFAULT_MARIONETTE_SDF)
        )
        plant, _ = load_marionette_plant(path)
        sdf_parameters = load_marionette_parameters(path, plant=plant)
        if parameters is None:
            parameters = sdf_parameters
        else:
            _check_same_plant(parameters, sdf_parameters)
        self.parameters = parameters
        self.sdf = sdf_parameters.source
        self.integrator_name = integrator
        self.accuracy = float(accuracy)
        self.max_step = float(max_step)
        self.plant = plant
        self.q_index = np.asarray(sdf_parameters.drake_q_index, int)
        self.v_index = np.array([_velocity_index(plant, int(i)) for i in self.q_index])

        builder = DiagramBuilder()
        builder.AddSystem(plant)
        self.strings = StringForceSystem(plant, parameters)
        self.handles = Integrator(_NUM_P)
        self.driver = HandleDriver(self.q_index, self.v_index)
        for system in (self.strings, self.handles, self.driver):
            builder.AddSystem(system)
        builder.Connect(plant.get_body_poses_output_port(), self.strings.poses_port)
        builder.Connect(self.handles.get_output_port(), self.strings.p_port)
        builder.Connect(self.strings.GetOutputPort("forces"), plant.get_applied_spatial_force_input_port())
        builder.Connect(plant.get_state_output_port(), self.driver.state_port)
        builder.Connect(self.handles.get_output_port(), self.driver.p_port)
        builder.Connect(self.driver.GetOutputPort("u"), self.handles.get_input_port())
        self.diagram = builder.Build()
        self.simulator = Simulator(self.diagram)
        self.integrator = ResetIntegratorFromFlags(self.simulator, integrator, self.max_step)
        self.integrator.set_target_accuracy(self.accuracy)
        context = self.simulator.get_mutable_context()
        self._plant_context = plant.GetMyMutableContextFromRoot(context)
        self._handles_context = self.handles.GetMyMutableContextFromRoot(context)
        self._strings_context = self.strings.GetMyContextFromRoot(context)
        self._bodies = [plant.GetBodyByName(marionette_body_name(k)) for k in range(NUM_POINTS)]
        self._com = [np.asarray(b.default_com(), float) for b in self._bodies]
        self._body_indices = [int(b.index()) for b in self._bodies]
        self._com_homogeneous = [np.append(c, 1.0) for c in self._com]

    @property
    def description(self) -> str:
        """The integrator and its accuracy, in words."""
        return (
            f"Drake Simulator on the MultibodyPlant of {self.sdf.name} with the strings as applied spatial "
            f"forces, {self.integrator_name} error-controlled, target accuracy {self.accuracy:g}"
        )

    # -- state ---------------------------------------------------------------
    def set_state(self, x) -> None:
        """Put ``x = (q, nu, p)`` (30,) into the simulator's context."""
        x = np.asarray(x, float)
        qv = np.zeros(2 * _NUM_Q)
        qv[self.q_index] = x[:_NUM_Q]
        qv[_NUM_Q + self.v_index] = x[_NUM_Q : 2 * _NUM_Q]
        self.plant.SetPositionsAndVelocities(self._plant_context, qv)
        self.handles.set_integral_value(self._handles_context, x[2 * _NUM_Q :])

    def state(self) -> np.ndarray:
        """The simulator's ``x = (q, nu, p)`` (30,)."""
        qv = self.plant.GetPositionsAndVelocities(self._plant_context)
        p = self._handles_context.get_continuous_state_vector().CopyToVector()
        return np.concatenate([qv[self.q_index], qv[_NUM_Q + self.v_index], p])

    def points(self) -> np.ndarray:
        """The ten points ``rho_1..rho_10`` (10, 2) [m] of the simulator's state, from the plant's body poses."""
        poses = self.plant.get_body_poses_output_port().Eval(self._plant_context)
        return np.array([_in_world(poses[b], c)[[0, 2]] for b, c in zip(self._body_indices, self._com_homogeneous)])

    def points_of(self, x) -> np.ndarray:
        """The ten points (10, 2) [m] of state ``x`` (30,) by the plant's kinematics (sets the context's state)."""
        self.set_state(x)
        return self.points()

    # -- runs ----------------------------------------------------------------
    def simulate(self, x0, times, controller: Callable[[float, np.ndarray], np.ndarray] | None = None) -> RefereeRun:
        """Start at ``x0`` (30,) at ``times[0]`` [s] and advance to every one of ``times`` (K,), increasing.

        ``controller(t, x) -> u`` (8,) the handle velocities at time ``t`` and state ``x`` (default: 0,
        the handles held still).  Every sample time ends an integration step (``AdvanceTo``), so a
        kink of ``u`` at a sample time is not stepped over.  Raises :class:`SolverError` when the
        integrator fails or the state turns non-finite.
        """
        x0 = check_finite("x0", x0)
        if x0.shape != (2 * _NUM_Q + _NUM_P,):
            raise InputError(f"x0 must have shape (30,), got {x0.shape}")
        times = check_finite("times", np.atleast_1d(times))
        if times.ndim != 1 or np.any(np.diff(times) <= 0):
            raise InputError("times must be a strictly increasing 1-D array")
        self.driver.controller = controller if controller is not None else (lambda t, x: np.zeros(_NUM_P))
        context = self.simulator.get_mutable_context()
        context.SetTime(float(times[0]))
        self.set_state(x0)
        self.integrator.ResetStatistics()
        self.simulator.Initialize()
        states = np.empty((times.size, x0.size))
        points = np.empty((times.size, NUM_POINTS, 2))
        started = time.perf_counter()
        for i, t in enumerate(times):
            if i:
                try:
                    self.simulator.AdvanceTo(float(t))
                except RuntimeError as error:
                    raise SolverError(
                        f"referee: Drake's {self.integrator_name} failed before t = {t:.6g} s "
                        f"(from t = {times[0]:.6g} s, x0 = {format_vector(x0)}): {str(error).splitlines()[0]}"
                    ) from None
            states[i] = self.state()
            if not np.all(np.isfinite(states[i])):
                raise SolverError(f"referee: the state turned non-finite at t = {t:.6g} s")
            points[i] = self.points()
        wall = time.perf_counter() - started
        return RefereeRun(
            times=times.copy(),
            states=states,
            points=points,
            steps=int(self.integrator.get_num_steps_taken()),
            derivative_evaluations=int(self.integrator.get_num_derivative_evaluations()),
            wall_seconds=wall,
        )


def _velocity_index(plant, position_index: int) -> int:
    """Drake's velocity index of the one-degree-of-freedom joint whose position index is ``position_index``."""
    from pydrake.multibody.tree import JointIndex

    for j in range(plant.num_joints()):
        joint = plant.get_joint(JointIndex(j))
        if joint.num_positions() == 1 and joint.position_start() == position_index:
            return int(joint.velocity_start())
    raise ModelError(f"no one-degree-of-freedom joint has position index {position_index}")


def _check_same_plant(given: MarionetteParameters, sdf: MarionetteParameters) -> None:
    """Refuse parameters that differ from the SDF's in anything the referee's plant takes from the file."""
    for name in ("masses", "rods", "mu", "gravity"):
        a, b = np.asarray(getattr(given, name), float), np.asarray(getattr(sdf, name), float)
        if a.shape != b.shape or not np.allclose(a, b, rtol=1e-12, atol=0.0):
            raise InputError(
                f"referee: parameters.{name} differs from {sdf.source.name}'s; the referee's plant is the SDF "
                "(only the strings' k1, k2 and rest lengths may differ): change the file instead"
            )
    for name in ("k1", "k2"):
        value = float(getattr(given, name))
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"referee: parameters.{name} must be positive, got {value}")


def with_string_constant(system, k1_scale: float):
    """A :class:`~workbench.marionette.system.Marionette` like ``system`` with the strings' ``k1`` times ``k1_scale``.

    The plant-parameter check of the closed-loop re-simulation (``k1`` off by +-5 %: 1.05, 0.95).
    """
    from workbench.marionette.system import Marionette

    if not (np.isfinite(k1_scale) and k1_scale > 0):
        raise InputError(f"k1_scale must be positive, got {k1_scale}")
    parameters = system.parameters.replace(k1=float(system.parameters.k1) * float(k1_scale))
    return Marionette(parameters=parameters, compiled=getattr(system, "compiled", True))


def marionette_start_perturbation(
    seed: int = 0, handles: float = 0.01, joints: float = 0.01, pelvis: float = 0.0
) -> np.ndarray:
    """A start offset (30,) for the marionette: every handle moved ``handles`` [m] in a random direction,
    every rod joint turned by ``+-joints`` [rad] (random signs), the pelvis moved ``pelvis`` [m]; no velocity.

    The closed-loop re-simulation's perturbed start (1 cm on the handles, 0.01 rad on the joints).
    """
    rng = np.random.default_rng(seed)
    offset = np.zeros(2 * _NUM_Q + _NUM_P)
    angle = rng.uniform(0.0, 2 * np.pi, size=4)
    offset[2 * _NUM_Q :] = (handles * np.stack([np.cos(angle), np.sin(angle)], axis=1)).ravel()
    offset[2:_NUM_Q] = joints * rng.choice([-1.0, 1.0], size=_NUM_Q - 2)
    direction = rng.uniform(0.0, 2 * np.pi)
    offset[:2] = pelvis * np.array([np.cos(direction), np.sin(direction)])
    return offset
