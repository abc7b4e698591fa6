"""The robot as a value (bert_gym.robot.Robot): its checks, its presets, and every parameter
measured where it matters, in MuJoCo: in a model built from it and in a compiled model edited
in place (bert_gym.model_edit), which must be the same model."""

from __future__ import annotations

import json
import math
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from bert_gym import kinematics as kin
from bert_gym import model as bm
from bert_gym import randomize, robot
from bert_gym.model_edit import ModelEditor
from bert_gym.robot import THESIS, Robot

# a robot that differs from the thesis' in every field a compiled model takes in place
EDITED = THESIS.with_overrides(
    {
        "spring_stiffness": 2.4,
        "spring_damping": 0.05,
        "servo_kp": 55.0,
        "servo_stall_torque": 3.9,
        "servo_no_load_speed": 8.0,
        "servo_rotor_inertia": 3e-4,
        "servo_rotor_mass": 2e-4,
        "joint_friction": 0.03,
        "joint_damping": 0.004,
        "joint_armature": 2e-5,
        "trunk_mass": 2.6,
        "thigh_mass": 0.06,
        "shank_mass": 0.025,
        "com_offset": [0.004, -0.003, 0.001],
        "friction": 0.55,
        "contact_stiffness": 4e5,
        "contact_damping": 1500.0,
    }
)
# the arrays of a compiled model the robot's in-place fields reach (directly or by mj_setConst)
ROBOT_ARRAYS = (
    "body_mass",
    "body_inertia",
    "body_ipos",
    "body_subtreemass",
    "body_invweight0",
    "dof_invweight0",
    "dof_damping",
    "dof_frictionloss",
    "dof_armature",
    "tendon_stiffness",
    "tendon_damping",
    "tendon_invweight0",
    "actuator_gainprm",
    "actuator_biasprm",
    "actuator_forcerange",
    "actuator_acc0",
    "geom_friction",
    "geom_solref",
    "geom_solimp",
)


def edited_model(bot: Robot, actuation: str = "sea", fixed_base: bool = False) -> mujoco.MjModel:
    """The thesis' compiled model with ``bot`` written in place."""
    m = bm.build_model(actuation, fixed_base=fixed_base)
    ModelEditor(m, THESIS, actuation, bm.DEFAULT_PHYSICS).apply(mujoco.MjData(m), bot)
    return m


def both_models(bot: Robot, fixed_base: bool = False) -> list[mujoco.MjModel]:
    """``bot``'s model built from its MJCF and the thesis' model edited to ``bot``."""
    return [bm.build_model(fixed_base=fixed_base, robot=bot), edited_model(bot, "sea", fixed_base)]


# --- the value -------------------------------------------------------------------------------
def test_every_field_has_unit_source_and_range_and_the_module_names_are_thesis() -> None:
    for name, f in robot.FIELDS.items():
        assert f.metadata["source"], name
        assert "unit" in f.metadata, name
        assert "range" in f.metadata or "choices" in f.metadata, name
    assert robot.M_TOTAL == THESIS.total_mass == pytest.approx(2.52)
    assert robot.SPRING_STIFFNESS == THESIS.spring_stiffness == 1.75
    assert robot.SERVO_DAMPING == THESIS.servo_damping == pytest.approx(0.3603, abs=1e-4)
    assert robot.SHOULDER_POSITIONS.tolist() == [list(p) for p in THESIS.shoulder_positions]
    assert robot.resolve(None) is THESIS and robot.resolve("thesis") == THESIS


def test_a_misspelt_field_is_named_with_the_known_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['spring_stifness'\].*trunk_mass"):
        robot.resolve({"spring_stifness": 2.0})
    with pytest.raises(ValueError, match="unknown field"):
        gym.make("BertCrawl-v0", robot={"frction": 0.5})


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"friction": -0.1}, r"friction must be in \[0.01, 3\]"),
        ({"spring_stiffness": 0.0}, r"spring_stiffness must be in \[0.1, 50\] Nm/rad"),
        ({"trunk_mass": float("nan")}, "trunk_mass"),
        ({"servo_kp": True}, "servo_kp"),
        ({"com_offset": [0.0, 0.0]}, "com_offset must be a list of 3 numbers"),
        ({"com_offset": [0.0, 0.2, 0.0]}, r"com_offset's 3 numbers must be in \[-0.05, 0.05\] m"),
        ({"thigh_length": 0.05, "shank_length": 0.05}, "thigh_length \\+ shank_length"),
        ({"knee": "sideways"}, "knee must be one of"),
    ],
)
def test_an_out_of_range_value_names_the_field_and_its_range(overrides: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        robot.resolve(overrides)


def test_bad_robot_arguments_are_rejected_before_any_build() -> None:
    for value, match in ((3, "robot must be None, a preset"), ("bert3", "one of the presets")):
        with pytest.raises(ValueError, match=match):
            gym.make("BertCrawl-v0", robot=value)


def test_presets_and_json_round_trip() -> None:
    later = robot.resolve("hardware_2023")
    assert later.total_mass == pytest.approx(3.1)
    assert (later.spring_stiffness, later.servo_stall_torque) == (2.75, 4.0)
    same = {n for n in robot.FIELDS if getattr(later, n) == getattr(THESIS, n)}
    assert same == set(robot.FIELDS) - {"trunk_mass", "spring_stiffness", "servo_stall_torque"}
    for bot in (THESIS, later, EDITED):
        text = json.dumps(bot.to_dict())
        assert robot.resolve(json.loads(text)) == bot
    assert robot.resolve({"preset": "hardware_2023", "friction": 0.5}).spring_stiffness == 2.75


def test_info_reports_the_robot_in_force_as_json() -> None:
    env = gym.make("BertCrawl-v0", robot={"friction": 0.45})
    _, info = env.reset(seed=0)
    _, _, _, _, step_info = env.step(env.unwrapped.last_action)
    for i in (info, step_info):
        assert robot.resolve(json.loads(json.dumps(i["robot"]))) == THESIS.with_overrides(
            {"friction": 0.45}
        )
    env.close()


# --- every parameter reaches the physics --------------------------------------------------------
def test_the_model_edited_in_place_is_the_model_built_from_the_robot() -> None:
    for actuation in ("sea", "ideal"):
        built = bm.build_model(actuation, robot=EDITED)
        edited = edited_model(EDITED, actuation)
        for name in ROBOT_ARRAYS:
            np.testing.assert_allclose(
                getattr(edited, name), getattr(built, name), rtol=1e-8, atol=1e-14, err_msg=name
            )


def test_applying_the_nominal_robot_restores_the_compiled_model_bit_for_bit() -> None:
    m = bm.build_model()
    before = {name: getattr(m, name).copy() for name in ROBOT_ARRAYS}
    editor = ModelEditor(m, THESIS, "sea", bm.DEFAULT_PHYSICS)
    d = mujoco.MjData(m)
    editor.apply(d, EDITED)
    assert not np.array_equal(m.body_invweight0, before["body_invweight0"])
    editor.apply(d, THESIS)
    for name, values in before.items():
        np.testing.assert_array_equal(getattr(m, name), values, err_msg=name)
    with pytest.raises(ValueError, match="geometry"):
        editor.apply(d, THESIS.with_overrides({"thigh_length": 0.09}))


def static_deflections(m: mujoco.MjModel, torque: float) -> tuple[float, float]:
    """Weld-base model, no gravity, legs straight down with the servos commanded there:
    ``torque`` (Nm) on the Fr hip's output shaft; at rest, the spring deflection ``theta1 - q1``
    and the servo's own ``theta_cmd - theta1`` (rad)."""
    m.opt.gravity[:] = 0.0
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT  # straight legs reach the floor
    d = mujoco.MjData(m)  # qpos0 and ctrl 0: every angle 0
    d.qfrc_applied[m.joint("hip_Fr").dofadr[0]] = torque
    mujoco.mj_step(m, d, nstep=20000)  # 20 s
    assert np.abs(d.qvel).max() < 1e-5  # at rest
    theta = d.qpos[m.joint("motor1_Fr").qposadr[0]]
    q1 = d.qpos[m.joint("hip_Fr").qposadr[0]]
    return theta - q1, d.ctrl[m.actuator("servo1_Fr").id] - theta


@pytest.mark.parametrize("bot", [THESIS, EDITED], ids=["thesis", "edited"])
def test_spring_deflection_and_servo_compliance_under_a_known_torque(bot: Robot) -> None:
    torque = 0.2  # Nm on the output shaft
    for m in both_models(bot, fixed_base=True):
        spring, servo = static_deflections(m, torque)
        assert spring == pytest.approx(-torque / bot.spring_stiffness, rel=1e-3)
        assert servo == pytest.approx(-torque / bot.servo_kp, rel=1e-3)


def test_servo_torque_saturates_at_the_stall_torque() -> None:
    for m in both_models(EDITED, fixed_base=True):
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        d.ctrl[:] += 1.0  # a step far beyond what the servo can hold
        mujoco.mj_step(m, d)
        np.testing.assert_allclose(np.abs(d.actuator_force), EDITED.servo_stall_torque)


def test_total_mass_and_centre_of_mass() -> None:
    for bot in (THESIS, EDITED):
        for m in both_models(bot):
            assert mujoco.mj_getTotalmass(m) == pytest.approx(bot.total_mass, rel=1e-9)
            np.testing.assert_allclose(m.body_ipos[m.body("trunk").id], bot.com_offset)


def test_contact_friction_is_the_robots_in_every_foot_contact() -> None:
    for kwargs in ({"robot": {"friction": 0.55}}, {"randomize": {"friction": [0.55, 0.55]}}):
        env = gym.make("BertCrawl-v0", terrain="tiles", **kwargs)
        env.reset(seed=0)
        d = env.unwrapped.data
        assert d.ncon >= 4
        np.testing.assert_allclose(d.contact.friction[: d.ncon, :2], 0.55)
        env.close()


def hip_friction_run(m: mujoco.MjModel, torque: float, steps: int) -> tuple[float, float]:
    """Weld base, no gravity or contacts, legs straight: ``torque`` (Nm) on the Fr hip's shaft
    for ``steps`` physics steps; the shaft's rotation (rad) and the friction torque acting on
    it then (Nm, MuJoCo's frictionloss constraint force)."""
    m.opt.gravity[:] = 0.0
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    d = mujoco.MjData(m)  # legs straight down, servos commanded there
    dof = m.joint("hip_Fr").dofadr[0]
    d.qfrc_applied[dof] = torque
    mujoco.mj_step(m, d, nstep=steps)
    rows = (d.efc_type == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF) & (d.efc_id == dof)
    return float(d.qpos[m.joint("hip_Fr").qposadr[0]]), float(d.efc_force[rows].sum())


def test_joint_friction_is_the_shafts_frictionloss_measured_as_a_friction_torque() -> None:
    """MuJoCo's frictionloss is a regularised Coulomb friction: a shaft driven past it feels
    exactly ``joint_friction`` against it, and a torque below it makes the shaft creep slowly
    (here 5x slower than without friction over 10 ms) instead of holding it for ever."""
    friction = 0.04  # Nm
    moved_free, _ = hip_friction_run(bm.build_model(fixed_base=True), 0.5 * friction, 10)
    for m in both_models(THESIS.with_overrides({"joint_friction": friction}), fixed_base=True):
        dofs = [m.joint(f"{j}_{leg}").dofadr[0] for leg in robot.LEG_NAMES for j in ("hip", "knee")]
        np.testing.assert_array_equal(m.dof_frictionloss[dofs], friction)
        _, sliding = hip_friction_run(m, 2 * friction, 5)
        assert sliding == pytest.approx(-friction, rel=1e-6)
        moved, _ = hip_friction_run(m, 0.5 * friction, 10)
        assert 0 < moved < 0.2 * moved_free, (moved, moved_free)


def test_contact_stiffness_sets_the_static_depth_under_load() -> None:
    for kwargs in (
        {"robot": {"contact_stiffness": 2e5}},
        {"randomize": {"contact_stiffness": [2e5, 2e5]}},
    ):
        env = gym.make("BertCrawl-v0", reset_noise_scale=0.0, **kwargs)
        env.reset(seed=0)
        u = env.unwrapped
        for _ in range(50):  # 1 s standing
            env.step(u.last_action)
        d, m = u.data, u.model
        f6 = np.zeros(6)
        depths, forces = [], []
        for i in range(d.ncon):
            mujoco.mj_contactForce(m, d, i, f6)
            depths.append(-d.contact.dist[i])
            forces.append(f6[0])
        np.testing.assert_allclose(np.array(forces) / np.array(depths), 2e5, rtol=0.05)
        env.close()


def test_link_lengths_are_the_distances_between_the_joints_and_the_foot_sites() -> None:
    bot = THESIS.with_overrides({"thigh_length": 0.09, "shank_length": 0.07})
    m = bm.build_model(robot=bot)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)  # qpos0: legs straight down
    for leg in robot.LEG_NAMES:
        hip, knee = (d.xanchor[m.joint(f"{j}_{leg}").id] for j in ("hip", "knee"))
        foot = d.site_xpos[m.site(f"foot_{leg}").id]
        assert np.linalg.norm(knee - hip) == pytest.approx(0.09, abs=1e-12)
        assert np.linalg.norm(foot - knee) == pytest.approx(0.07, abs=1e-12)


def test_the_env_stands_on_a_robot_of_other_lengths_and_estimates_with_its_kinematics() -> None:
    bot = {"thigh_length": 0.09, "shank_length": 0.075}
    env = gym.make("BertCrawl-v0", robot=bot)
    obs, info = env.reset(seed=0)
    for _ in range(25):
        obs, _, terminated, _, info = env.step(env.unwrapped.last_action)
    assert not terminated and info["support_feet"] == 4
    s = env.unwrapped.observation_structure
    roll, pitch = obs[s["imu"]][:2].astype(float)
    q = obs[s["joint_angles"]].astype(float)
    task = kin.task_coordinates(q, roll, pitch, robot.resolve(bot))
    np.testing.assert_allclose(obs[s["task_coordinates"]], task, atol=1e-6)
    z_b = info["trunk_position"][2] - 0.0  # flat ground at 0
    assert task[1] == pytest.approx(z_b, abs=2e-3)
    env.close()


def test_a_preset_stands_with_its_weight_on_its_feet() -> None:
    env = gym.make("BertCrawl-v0", robot="hardware_2023", reset_noise_scale=0.0)
    env.reset(seed=0)
    for _ in range(25):
        _, _, terminated, _, info = env.step(env.unwrapped.last_action)
    assert not terminated
    weight = 3.1 * robot.GRAVITY
    assert info["contact_forces"].sum() == pytest.approx(weight, rel=0.02)
    assert math.isclose(info["trunk_rpy"][1], 0.0, abs_tol=0.01)
    env.close()


def test_the_documentation_names_every_field_and_every_default_range() -> None:
    text = (Path(__file__).resolve().parents[1] / "docs" / "randomization.md").read_text()
    fields, defaults = text.split('### `"default"`')
    for name in robot.FIELDS:
        assert f"| `{name}` |" in fields, name
    for name in randomize.DEFAULT:
        assert f"`{name}`" in defaults.split("## Sensors")[0], name
    for name in robot.PRESETS:
        assert f'`"{name}"`' in fields, name
