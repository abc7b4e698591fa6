"""A robot's parameters written into an already compiled ``BertCrawl-v0`` model, in place.

Rebuilding the MJCF costs tens of milliseconds; most of :class:`bert_gym.robot.Robot` can be
written straight into ``MjModel``'s arrays instead (as MuJoCo Playground's ``randomize.py`` edits
one ``mjx.Model`` per world): springs (``tendon_stiffness``, ``tendon_damping``; under
``"ideal"`` the position actuators' gains), servos (``actuator_gainprm``/``biasprm``,
``actuator_forcerange``, the rotors' ``dof_damping`` and ``dof_armature``), shafts
(``dof_damping``, ``dof_frictionloss``, ``dof_armature``), masses (``body_mass`` with
``body_inertia`` scaled by the same factor, the trunk's ``body_ipos``), foot-ground friction
(``geom_friction`` of the robot's geoms, which have ``priority="1"`` and so decide every contact's
friction) and the contact law. After the writes ``mj_setConst`` recomputes what MuJoCo derives
at compile time (``body_invweight0`` among them), and the robot geoms' ``solref``/``solimp`` are
recomputed from it (:func:`bert_gym.model.contact_parameters`). Geometry
(:data:`bert_gym.robot.GEOMETRY_FIELDS`) changes bodies and sites: it needs a rebuilt model.

Every write starts from the arrays the model was compiled with (kept at construction), so
draws never compound: applying the nominal robot restores the compiled model bit for bit. A robot
of other geometry is built anew and copied into the model (:func:`copy_model`).
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from bert_gym import model as bert_model
from bert_gym.robot import GEOMETRY_FIELDS, LEG_NAMES, Robot

# the model arrays the editor writes; each is restored from the compiled model before a write
_EDITED = (
    "tendon_stiffness",
    "tendon_damping",
    "actuator_gainprm",
    "actuator_biasprm",
    "actuator_forcerange",
    "dof_damping",
    "dof_frictionloss",
    "dof_armature",
    "body_mass",
    "body_inertia",
    "body_ipos",
    "geom_friction",
    "geom_solref",
    "geom_solimp",
)


def copy_model(source: mujoco.MjModel, target: mujoco.MjModel) -> None:
    """Copy every array and statistic of ``source`` into ``target``, a model of the same
    structure (the same bodies, joints, geoms, ... in the same order: the same MJCF with other
    numbers), so that everything holding ``target`` (the env, its renderer) sees ``source``."""
    if not _ARRAYS:
        names = [n for n in dir(source) if not n.startswith("_")]  # (_sizes: read-only)
        _ARRAYS.extend(n for n in names if isinstance(getattr(source, n), np.ndarray))
    for name in _ARRAYS:
        getattr(target, name)[...] = getattr(source, name)
    for name in ("center", "extent", "meaninertia", "meanmass", "meansize"):
        setattr(target.stat, name, getattr(source.stat, name))


_ARRAYS: list[str] = []  # MjModel's arrays, by name (read off the first model copied)


class ModelEditor:
    """Writes robots into one compiled model of ``nominal`` (built with ``actuation`` under the
    physics preset ``physics_name``)."""

    def __init__(
        self, model: mujoco.MjModel, nominal: Robot, actuation: str, physics_name: str
    ) -> None:
        self._model = model
        self._nominal = nominal
        self._sea = actuation == "sea"
        self._actuation = actuation
        self._contact_mass = bert_model.PHYSICS[physics_name].contact_mass
        self._snapshot = {name: getattr(model, name).copy() for name in _EDITED}
        self._dirty = False
        self._compiled: mujoco.MjModel | None = None  # a copy, kept once another geometry comes
        self._rebuilt = False

        def ids(kind: str, names: list[str]) -> np.ndarray:
            return np.array([getattr(model, kind)(n).id for n in names], dtype=np.intp)

        def dofs(names: list[str]) -> np.ndarray:
            return np.array([int(model.joint(n).dofadr[0]) for n in names], dtype=np.intp)

        pairs = [(s, leg) for leg in LEG_NAMES for s in (1, 2)]
        self._actuators = ids("actuator", [f"servo{s}_{leg}" for s, leg in pairs])
        self._outputs = dofs([f"{j}_{leg}" for leg in LEG_NAMES for j in ("hip", "knee")])
        if self._sea:
            self._springs = ids("tendon", [f"spring{s}_{leg}" for s, leg in pairs])
            self._rotors = dofs([f"motor{s}_{leg}" for s, leg in pairs])
            self._rotor_bodies = ids("body", [f"rotor{s}_{leg}" for s, leg in pairs])
        self._trunk = model.body("trunk").id
        self._thighs = ids("body", [f"thigh_{leg}" for leg in LEG_NAMES])
        self._shanks = ids("body", [f"shank_{leg}" for leg in LEG_NAMES])
        bodies = ids("body", list(bert_model.COLLIDING_BODIES))
        self._geoms = np.flatnonzero(np.isin(model.geom_bodyid, bodies))
        self._geom_bodies = model.geom_bodyid[self._geoms].tolist()

    @property
    def model(self) -> mujoco.MjModel:
        """The model edited."""
        return self._model

    @property
    def nominal(self) -> Robot:
        """The robot the model was compiled from."""
        return self._nominal

    def apply(self, data: mujoco.MjData, robot: Robot) -> bool:
        """Make the model ``robot``'s (``data`` is scratch for ``mj_setConst``: set the state
        afterwards). Raises ``ValueError`` when ``robot``'s geometry differs from the compiled
        model's. True when the model held another geometry before (:meth:`rebuild`): then its
        terrain is the compiled model's again, to be placed anew."""
        changed = [
            name for name in GEOMETRY_FIELDS if getattr(robot, name) != getattr(self._nominal, name)
        ]
        if changed:
            raise ValueError(f"{changed} change the model's geometry: build a new model")
        rebuilt = self._rebuilt
        if rebuilt:  # the model holds another geometry: the compiled one's arrays first
            copy_model(self._compiled, self._model)
            self._rebuilt, self._dirty = False, False
        m = self._model
        for name, values in self._snapshot.items():
            getattr(m, name)[:] = values
        if robot == self._nominal:
            if self._dirty:  # the derived constants of the compiled model again
                mujoco.mj_setConst(m, data)
                self._dirty = False
            return rebuilt
        self._write_actuation(robot)
        self._write_masses(robot)
        m.dof_damping[self._outputs] = robot.joint_damping
        m.dof_frictionloss[self._outputs] = robot.joint_friction
        m.dof_armature[self._outputs] = robot.joint_armature
        m.geom_friction[self._geoms, 0] = robot.friction
        mujoco.mj_setConst(m, data)
        invweight = m.body_invweight0[:, 0].tolist()
        for geom, body in zip(self._geoms.tolist(), self._geom_bodies, strict=True):
            solref, solimp = bert_model.contact_parameters(
                invweight[body], self._contact_mass, robot.contact_stiffness, robot.contact_damping
            )
            m.geom_solref[geom] = solref
            m.geom_solimp[geom] = solimp
        self._dirty = True
        return rebuilt

    def rebuild(self, robot: Robot, grid: bert_model.HeightfieldGrid, physics_name: str) -> None:
        """Make the model ``robot``'s, whatever its geometry: build it and copy it in (its
        terrain is the built model's flat one: place the terrain again)."""
        if self._compiled is None:
            self._compiled = copy.copy(self._model)
        built = bert_model.build_model(self._actuation, grid, False, physics_name, robot)
        copy_model(built, self._model)
        self._rebuilt = True

    def _write_actuation(self, robot: Robot) -> None:
        """Springs and servos: under ``"sea"`` tendons, position servos and rotors; under
        ``"ideal"`` the position actuators that stand for the springs (kp = k, kv = damping)."""
        m, acts = self._model, self._actuators
        if self._sea:
            m.tendon_stiffness[self._springs] = robot.spring_stiffness
            m.tendon_damping[self._springs] = robot.spring_damping
            m.actuator_gainprm[acts, 0] = robot.servo_kp
            m.actuator_biasprm[acts, 1] = -robot.servo_kp
            torque = robot.servo_stall_torque
            m.actuator_forcerange[acts] = (-torque, torque)
            m.dof_damping[self._rotors] = robot.servo_damping
            m.dof_armature[self._rotors] = robot.servo_rotor_inertia
            m.body_mass[self._rotor_bodies] = robot.servo_rotor_mass
        else:
            m.actuator_gainprm[acts, 0] = robot.spring_stiffness
            m.actuator_biasprm[acts, 1] = -robot.spring_stiffness
            m.actuator_biasprm[acts, 2] = -robot.spring_damping

    def _write_masses(self, robot: Robot) -> None:
        """Masses, each body's inertia scaled with its mass (same shape), the trunk's CoM."""
        m, nominal = self._model, self._nominal
        trunk_mass, _ = bert_model.trunk_inertial(robot, self._actuation)
        nominal_trunk, _ = bert_model.trunk_inertial(nominal, self._actuation)
        scales = (
            ([self._trunk], trunk_mass / nominal_trunk),
            (self._thighs, robot.thigh_mass / nominal.thigh_mass),
            (self._shanks, robot.shank_mass / nominal.shank_mass),
        )
        for bodies, scale in scales:
            m.body_mass[bodies] = self._snapshot["body_mass"][bodies] * scale
            m.body_inertia[bodies] = self._snapshot["body_inertia"][bodies] * scale
        m.body_ipos[self._trunk] = robot.com_offset
