"""The marionette's SDF: loading it into a ``MultibodyPlant``, checking it, extracting its parameters.

The model (paper section 3.3, Fig. 5; ``sdf/marionette.sdf``, ``docs/marionette.md``) is a
planar tree of ten point masses ``m1..m10`` (:mod:`workbench.marionette.body_plan`) joined by nine
massless rods.  Its generalized coordinates, in the order this workbench uses, are

    q = (pelvis_x, pelvis_z, theta_1..theta_9)       shape (11,)

where ``theta_r`` is the relative angle of rod ``RODS[r]`` about world ``+y`` (so a positive
angle turns ``+z`` towards ``+x``).  Drake may number its positions differently;
:attr:`MarionetteParameters.drake_q_index` maps ours to Drake's.

The SDF carries the strings as frames ``string_mI_pJ`` on the point masses, each with a
``<marionette:string rest_length=.. k1=.. k2=..>`` element (SDF has no such physics; Drake
ignores the element and :func:`load_marionette_parameters` reads it).  The paper's damping
``mu`` is the SDF joint damping, the same on all eleven joints.

Everything that is not this kind of model is refused with a :class:`ModelError` naming the
file and the reason.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workbench.errors import ModelError
from workbench.marionette.body_plan import NUM_POINTS, POINT_NAMES, RODS, ROOT, STRINGS

__all__ = [
    "DEFAULT_MARIONETTE_SDF",
    "MARIONETTE_NAMESPACE",
    "MarionetteParameters",
    "load_marionette_plant",
    "load_marionette_parameters",
    "marionette_body_name",
]

#: the project's marionette model.
DEFAULT_MARIONETTE_SDF = Path(__file__).resolve().parents[2] / "sdf" / "marionette.sdf"

#: XML namespace of the string elements in the SDF.
MARIONETTE_NAMESPACE = "https://example.invalid/marionette"

#: name of the prismatic joints that move the pelvis, in the order of q[0], q[1], and their world axes.
_PELVIS_JOINTS = (("pelvis_x", (1.0, 0.0, 0.0)), ("pelvis_z", (0.0, 0.0, 1.0)))

# geometric tolerance for "is a point mass", "lies in the plane", "is at the rod's end"
# (metres / kg m^2); SDF numbers are written with a few digits, so 1e-9 cannot reject a good file.
_GEOM_TOL = 1e-9


def marionette_body_name(point: int) -> str:
    """SDF link name of point ``point`` (0-based): ``pelvis`` for the root, ``<part>_rod`` otherwise."""
    return "pelvis" if point == ROOT else f"{POINT_NAMES[point]}_rod"


@dataclass(frozen=True)
class MarionetteParameters:
    """The numbers the marionette's dynamics need, read from its SDF.

    Fields (shapes; units):
        masses: (10,) kg, mass of ``m1..m10``.
        rods: (9, 2) m, the rod vectors ``d_r`` (x, z) of ``RODS[r]`` from parent to child
            point at ``q = 0``; the rod's child point is ``rho_c = rho_parent + R(phi_r) d_r``
            with ``phi_r`` the rod's absolute angle and ``R(phi) = [[cos, sin], [-sin, cos]]``
            (rotation about world ``+y``).
        rest_lengths: (4,) m, ``l_ij`` of the strings in :data:`STRINGS` order.
        k1: J, k2: 1/m^2, the string constants of ``U = sum k1 exp(k2 (|rho_i - p_j|^2 - l_ij^2))``.
        mu: damping, N s/m on the pelvis slides and N m s/rad on the rod joints.
        gravity: m/s^2, magnitude of gravity along ``-z``.
        drake_q_index: (11,) int, Drake's position index of each of our coordinates.
        source: the SDF file.
    """

    masses: np.ndarray
    rods: np.ndarray
    rest_lengths: np.ndarray
    k1: float
    k2: float
    mu: float
    gravity: float
    drake_q_index: np.ndarray
    source: Path

    @property
    def total_mass(self) -> float:
        return float(np.sum(self.masses))

    def replace(self, **changes) -> MarionetteParameters:
        """A copy with some fields changed (e.g. ``mu=0`` for an energy check)."""
        from dataclasses import replace

        return replace(self, **changes)


def load_marionette_plant(path=DEFAULT_MARIONETTE_SDF, plant=None):
    """Parse the SDF into a continuous ``MultibodyPlant`` (a new one unless ``plant`` is given) and finalize it.

    Returns ``(plant, model_instance)``.  Raises :class:`ModelError` naming the file when it
    is missing or Drake cannot parse it.
    """
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: marionette SDF not found")
    # Before Drake parses: it replaces an invalid inertia (a negative mass) by a default one of 1 kg with
    # only a log warning, and the file would then be judged on a mass it does not contain.
    _read_masses(path)
    if plant is None:
        plant = MultibodyPlant(time_step=0.0)
    try:
        instances = Parser(plant).AddModels(str(path))
    except Exception as exc:  # Drake reports parse errors as RuntimeError with the details
        raise ModelError(f"{path}: Drake could not parse the SDF: {exc}") from exc
    if len(instances) != 1:
        raise ModelError(f"{path}: expected one model, found {len(instances)}")
    plant.Finalize()
    return plant, instances[0]


def _refuse(path, reason):
    raise ModelError(f"{path}: not a planar marionette (a tree of point masses m1..m10 with four strings): {reason}")


def _read_masses(path: Path) -> dict:
    """The ``<mass>`` of every link's ``<inertial>`` as written in the file: {link name: kg}.

    Refuses, naming the file, the link and the value, a mass that is not a finite number >= 0.
    Read from the XML because Drake does not keep an invalid value: it loads such a link with a
    default inertia of 1 kg and only logs a warning.  A link without ``<mass>`` is absent (SDF's
    default, 1 kg, is what Drake loads for it).
    """
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"{path}: malformed XML: {exc}") from exc
    masses = {}
    for link in root.iter("link"):
        element = link.find("inertial/mass")
        if element is None:
            continue
        name = link.get("name")
        text = (element.text or "").strip()
        try:
            mass = float(text)
        except ValueError:
            raise ModelError(f"{path}: link {name!r} has <mass> {text!r}, not a number") from None
        if not (np.isfinite(mass) and mass >= 0):
            raise ModelError(f"{path}: link {name!r} has mass {text} kg; a mass must be finite and >= 0")
        masses[name] = mass
    return masses


def _read_strings(path: Path):
    """The ``<marionette:string>`` elements inside the string frames: {frame name: attributes}."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"{path}: malformed XML: {exc}") from exc
    found = {}
    for frame in root.iter("frame"):
        for element in frame.findall(f"{{{MARIONETTE_NAMESPACE}}}string"):
            found[frame.get("name")] = dict(element.attrib)
    return found


def load_marionette_parameters(path=DEFAULT_MARIONETTE_SDF, plant=None) -> MarionetteParameters:
    """Load (or take the already loaded ``plant`` of) the SDF, check it is a marionette, and extract its parameters.

    Checks, each refused with its reason: eleven degrees of freedom; the pelvis on a massless
    slider moved by prismatic joints along world x then z; each rod body hung from its
    parent's point mass by a revolute joint about world ``+y``; every body a point mass
    (zero rotational inertia) lying in the x-z plane; the four string frames at the point
    masses of :data:`STRINGS` with positive rest lengths and common positive ``k1``, ``k2``;
    equal damping on all joints; gravity along ``-z``.
    """
    from pydrake.multibody.tree import JointIndex

    path = Path(path)
    if plant is None:
        plant, _ = load_marionette_plant(path)
    file_masses = _read_masses(path)
    if plant.num_positions() != 11 or plant.num_velocities() != 11:
        _refuse(path, f"needs 11 positions and velocities, has {plant.num_positions()} and {plant.num_velocities()}")
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.zeros(11))
    world = plant.world_body()

    def body(name):
        if not plant.HasBodyNamed(name):
            _refuse(path, f"no link named {name!r}")
        return plant.GetBodyByName(name)

    def inboard_joint(b):
        for index in range(plant.num_joints()):
            joint = plant.get_joint(JointIndex(index))
            if joint.child_body().index() == b.index():
                return joint
        _refuse(path, f"link {b.name()!r} has no joint")

    def world_position(frame):
        return frame.CalcPoseInWorld(context).translation()

    def world_com(b):
        return plant.EvalBodyPoseInWorld(context, b).multiply(b.default_com())

    def loaded_mass(b):
        # Drake's mass, or a refusal when it is not the file's: Drake replaced an inertia it found invalid.
        mass = b.default_mass()
        written = file_masses.get(b.name())
        if written is not None and abs(mass - written) > _GEOM_TOL * max(1.0, abs(written)):
            _refuse(
                path,
                f"link {b.name()!r} has mass {written:g} kg in the file but Drake loaded {mass:g} kg "
                "(it replaces an inertia it finds invalid)",
            )
        return mass

    def check_point_mass(b):
        loaded_mass(b)
        M = b.default_spatial_inertia()
        inertia = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        if np.max(np.abs(inertia)) > _GEOM_TOL:
            _refuse(path, f"link {b.name()!r} has rotational inertia about its centre of mass (a point mass has none)")
        if abs(world_com(b)[1]) > _GEOM_TOL:
            _refuse(path, f"the mass of link {b.name()!r} lies off the x-z plane (y = {world_com(b)[1]:g})")

    def joint_axis_world(joint):
        axis_F = np.asarray(joint.revolute_axis() if joint.type_name() == "revolute" else joint.translation_axis())
        return joint.frame_on_child().CalcPoseInWorld(context).rotation().multiply(axis_F)

    # the pelvis: world -> slider (prismatic x) -> pelvis (prismatic z)
    pelvis = body("pelvis")
    chain = []
    b = pelvis
    for _ in range(2):
        joint = inboard_joint(b)
        chain.append(joint)
        b = joint.parent_body()
    if b.index() != world.index():
        _refuse(path, "the pelvis must hang on two prismatic joints from the world")
    slider = chain[0].parent_body()
    if abs(loaded_mass(slider)) > 0.0:
        _refuse(
            path, f"the intermediate slider link {slider.name()!r} must be massless, has {loaded_mass(slider):g} kg"
        )
    drake_q_index = np.zeros(11, dtype=int)
    dampings = []
    for k, (name, axis) in enumerate(_PELVIS_JOINTS):
        joint = chain[1 - k]
        if joint.name() != name or joint.type_name() != "prismatic":
            _refuse(
                path, f"coordinate {k} must be the prismatic joint {name!r}, found {joint.type_name()} {joint.name()!r}"
            )
        if np.max(np.abs(joint_axis_world(joint) - axis)) > _GEOM_TOL:
            _refuse(path, f"joint {name!r} must slide along world {axis}")
        drake_q_index[k] = joint.position_start()
        dampings.append(joint.default_damping())
    check_point_mass(pelvis)

    masses = np.zeros(NUM_POINTS)
    masses[ROOT] = pelvis.default_mass()
    point_world = {ROOT: world_com(pelvis)}
    rods = np.zeros((len(RODS), 2))
    for r, (p, c) in enumerate(RODS):
        b = body(marionette_body_name(c))
        joint = inboard_joint(b)
        parent_name = marionette_body_name(p)
        if joint.type_name() != "revolute":
            _refuse(path, f"link {b.name()!r} must hang on a revolute joint, has a {joint.type_name()} joint")
        if joint.parent_body().name() != parent_name:
            _refuse(
                path,
                f"link {b.name()!r} must hang from {parent_name!r} (m{p + 1}), hangs from {joint.parent_body().name()!r}",
            )
        if np.max(np.abs(joint_axis_world(joint) - (0.0, 1.0, 0.0))) > _GEOM_TOL:
            _refuse(path, f"joint {joint.name()!r} must turn about world +y")
        pivot = world_position(joint.frame_on_child())
        if np.max(np.abs(pivot - point_world[p])) > _GEOM_TOL:
            _refuse(path, f"joint {joint.name()!r} must sit at the point mass of {parent_name!r}")
        check_point_mass(b)
        masses[c] = b.default_mass()
        point_world[c] = world_com(b)
        rods[r] = (point_world[c] - pivot)[[0, 2]]
        if np.hypot(*rods[r]) <= _GEOM_TOL:
            _refuse(path, f"rod of {b.name()!r} has zero length")
        drake_q_index[2 + r] = joint.position_start()
        dampings.append(joint.default_damping())
    if np.any(masses <= 0):
        _refuse(path, f"every point mass must be positive, got {masses.tolist()}")
    if plant.num_bodies() != NUM_POINTS + 2:
        _refuse(
            path, f"expected {NUM_POINTS + 1} links (ten point masses and the slider), found {plant.num_bodies() - 1}"
        )
    if max(dampings) - min(dampings) > 0 or min(dampings) < 0:
        _refuse(path, f"all joints need the same non-negative damping mu, found {sorted(set(dampings))}")

    gravity = np.asarray(plant.gravity_field().gravity_vector())
    if abs(gravity[0]) > 0 or abs(gravity[1]) > 0 or gravity[2] > 0:
        _refuse(path, f"gravity must point along -z, is {gravity.tolist()}")

    elements = _read_strings(path)
    rest, k1s, k2s = [], set(), set()
    for k, j in STRINGS:
        name = f"string_m{k + 1}_p{j + 1}"
        if not plant.HasFrameNamed(name):
            _refuse(path, f"no string frame {name!r}")
        frame = plant.GetFrameByName(name)
        if frame.body().name() != marionette_body_name(k):
            _refuse(path, f"string frame {name!r} must be on link {marionette_body_name(k)!r}")
        if np.max(np.abs(world_position(frame) - point_world[k])) > _GEOM_TOL:
            _refuse(path, f"string frame {name!r} must sit at the point mass m{k + 1}")
        attrs = elements.get(name)
        if attrs is None:
            _refuse(path, f"string frame {name!r} lacks its <marionette:string> element")
        try:
            values = {key: float(attrs[key]) for key in ("rest_length", "k1", "k2")}
        except (KeyError, ValueError) as exc:
            _refuse(path, f"string frame {name!r}: rest_length, k1 and k2 must be numbers ({exc})")
        if not all(np.isfinite(v) and v > 0 for v in values.values()):
            _refuse(path, f"string frame {name!r}: rest_length, k1, k2 must be positive, got {values}")
        if attrs.get("point") not in (None, f"m{k + 1}") or attrs.get("end") not in (None, f"p{j + 1}"):
            _refuse(path, f"string frame {name!r} names point {attrs.get('point')!r} and end {attrs.get('end')!r}")
        rest.append(values["rest_length"])
        k1s.add(values["k1"])
        k2s.add(values["k2"])
    if len(k1s) != 1 or len(k2s) != 1:
        _refuse(
            path, f"all strings need the same k1 and k2 (paper section 3.3), found k1 {sorted(k1s)}, k2 {sorted(k2s)}"
        )
    return MarionetteParameters(
        masses=masses,
        rods=rods,
        rest_lengths=np.asarray(rest),
        k1=k1s.pop(),
        k2=k2s.pop(),
        mu=float(dampings[0]),
        gravity=float(-gravity[2]),
        drake_q_index=drake_q_index,
        source=path,
    )
