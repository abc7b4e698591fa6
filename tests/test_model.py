"""The MuJoCo model: exported assets, names, masses, and the physics of standing and servos."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from bert_gym import model as bm
from bert_gym import robot

WEIGHT = robot.M_TOTAL * robot.GRAVITY


def total_normal_force(m: mujoco.MjModel, d: mujoco.MjData) -> float:
    f6 = np.zeros(6)
    total = 0.0
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, f6)
        total += f6[0] * d.contact.frame[i][2]  # normal component along world z
    return total


def test_exported_assets_are_current(tmp_path: Path) -> None:
    bm.export_assets(tmp_path)
    for name in ("bert.xml", "scene.xml"):
        assert (tmp_path / name).read_text() == (bm.ASSETS_DIR / name).read_text(), (
            f"bert_gym/assets/{name} is stale: run python -c "
            "'from bert_gym import model; model.export_assets()'"
        )


def test_exported_scene_compiles_to_the_built_model() -> None:
    loaded = mujoco.MjModel.from_xml_path(str(bm.ASSETS_DIR / "scene.xml"))
    built = bm.build_model()
    for field in (
        "nq",
        "nv",
        "nu",
        "nbody",
        "ngeom",
        "ntendon",
        "nsensor",
        "nkey",
        "nhfield",
    ):
        assert getattr(loaded, field) == getattr(built, field), field
    for field in (
        "body_mass",
        "body_inertia",
        "body_pos",
        "jnt_range",
        "dof_damping",
        "dof_armature",
        "geom_size",
        "geom_friction",
        "geom_solref",
        "geom_solimp",
        "tendon_stiffness",
        "tendon_damping",
        "tendon_lengthspring",
        "actuator_gainprm",
        "actuator_biasprm",
        "actuator_forcerange",
        "key_qpos",
        "key_ctrl",
        "hfield_size",
        "hfield_data",
    ):
        np.testing.assert_array_equal(getattr(loaded, field), getattr(built, field), field)
    assert loaded.opt.timestep == built.opt.timestep == bm.PHYSICS[bm.DEFAULT_PHYSICS].timestep


@pytest.mark.parametrize("actuation", ["sea", "ideal"])
def test_every_element_is_named_and_masses_match_the_thesis(actuation: str) -> None:
    m = bm.build_model(actuation)
    for leg in robot.LEG_NAMES:
        for name in (f"hip_{leg}", f"knee_{leg}"):
            assert m.joint(name).type == mujoco.mjtJoint.mjJNT_HINGE
            np.testing.assert_array_equal(m.jnt_axis[m.joint(name).id], [0, 1, 0])
        for s in (1, 2):
            m.actuator(f"servo{s}_{leg}")
        m.site(f"foot_{leg}")
        if actuation == "sea":
            for s in (1, 2):
                m.joint(f"motor{s}_{leg}")
                assert m.tendon_stiffness[m.tendon(f"spring{s}_{leg}").id] == robot.SPRING_STIFFNESS
    assert mujoco.mj_getTotalmass(m) == pytest.approx(robot.M_TOTAL, rel=1e-12)
    for i, leg in enumerate(robot.LEG_NAMES):
        np.testing.assert_allclose(
            np.degrees(m.joint(f"hip_{leg}").range), np.degrees(robot.hip_range(i))
        )
        np.testing.assert_allclose(np.degrees(m.joint(f"knee_{leg}").range), [-120, 120])
    assert m.body("thigh_Fr").mass[0] == robot.M_THIGH
    assert m.body("shank_Fr").mass[0] == robot.M_SHANK


def test_spring_two_acts_on_q1_plus_knee() -> None:
    """Belt coupling, thesis §1.3: spring 2's torque k (theta2 - q2) acts on hip and knee."""
    m = bm.build_model("sea")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[m.joint("motor2_Fl").qposadr[0]] += 0.2
    mujoco.mj_forward(m, d)
    hip, knee = m.joint("hip_Fl").dofadr[0], m.joint("knee_Fl").dofadr[0]
    key = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, key, 0)
    mujoco.mj_forward(m, key)
    delta = d.qfrc_spring - key.qfrc_spring
    assert delta[hip] == pytest.approx(0.2 * robot.SPRING_STIFFNESS, rel=1e-9)
    assert delta[knee] == pytest.approx(0.2 * robot.SPRING_STIFFNESS, rel=1e-9)


def settle(actuation: str, seconds: float, kick: float = 0.0):
    """Stand on constant motor angles for ``seconds``; ``kick`` is an initial trunk velocity
    (m/s up, rad/s about x and y) that excites the stance."""
    m = bm.build_model(actuation)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qvel[2:5] = [kick, kick, kick]
    heights = []
    for _ in range(int(seconds / m.opt.timestep)):
        mujoco.mj_step(m, d)
        heights.append(d.qpos[2])
    return m, d, np.array(heights)


@pytest.mark.parametrize("actuation", ["sea", "ideal"])
def test_standing_with_constant_motor_angles_carries_the_weight(actuation: str) -> None:
    m, d, _ = settle(actuation, 3.0)
    mujoco.mj_forward(m, d)
    assert total_normal_force(m, d) == pytest.approx(WEIGHT, rel=0.01)
    assert all(w.number == 0 for w in d.warning)


def test_spring_torques_equal_k_times_deflection() -> None:
    m, d, _ = settle("sea", 2.0)
    mujoco.mj_forward(m, d)
    for leg in robot.LEG_NAMES:
        th1 = d.sensor(f"motor1_{leg}").data[0]
        th2 = d.sensor(f"motor2_{leg}").data[0]
        q1 = d.sensor(f"hip_{leg}").data[0]
        q2 = q1 + d.sensor(f"knee_{leg}").data[0]
        tau1 = robot.SPRING_STIFFNESS * (th1 - q1)
        tau2 = robot.SPRING_STIFFNESS * (th2 - q2)
        hip, knee = m.joint(f"hip_{leg}").dofadr[0], m.joint(f"knee_{leg}").dofadr[0]
        assert d.qfrc_spring[hip] == pytest.approx(tau1 + tau2, abs=1e-12)
        assert d.qfrc_spring[knee] == pytest.approx(tau2, abs=1e-12)
        # static load deflects the springs by about 10 degrees (planning probe, thesis Fig. 1.6)
        assert 8.0 < abs(math.degrees(th1 - q1)) < 13.0


def test_trunk_oscillation_decays_after_a_disturbance() -> None:
    _, _, z = settle("sea", 6.0, kick=0.1)
    n = int(1.0 / bm.PHYSICS[bm.DEFAULT_PHYSICS].timestep)
    first = np.ptp(z[:n])
    last = np.ptp(z[-n:])
    assert first > 1e-3  # the disturbance did excite the trunk
    assert last < 0.05 * first


def test_servo_reproduces_the_no_load_step_time() -> None:
    """Savox SV-1270TG: 0.11 s per 60 degrees at no load (datasheet); within 15 %."""
    m = bm.build_model("sea", fixed_base=True)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    for _ in range(1000):
        mujoco.mj_step(m, d)
    # rotate both servos of the rear-right leg: the whole leg swings, the knee stays put
    j = m.joint("motor1_Rr").qposadr[0]
    start = d.qpos[j]
    d.ctrl[m.actuator("servo1_Rr").id] += math.radians(60.0)
    d.ctrl[m.actuator("servo2_Rr").id] += math.radians(60.0)
    t0 = d.time
    while math.degrees(d.qpos[j] - start) < 59.0:  # within 1 degree of the target
        mujoco.mj_step(m, d)
        assert d.time - t0 < 0.5
    assert d.time - t0 == pytest.approx(0.11, rel=0.15)


def test_standing_pose_rejects_out_of_range_height() -> None:
    with pytest.raises(ValueError, match="shoulder_height"):
        bm.standing_pose(0.2)
    with pytest.raises(ValueError, match="actuation"):
        bm.build_model("hydraulic")


def test_physics_presets_set_the_options_and_the_env_frame_skip() -> None:
    import gymnasium as gym

    import bert_gym  # noqa: F401

    for name, preset in bm.PHYSICS.items():
        m = bm.build_model(physics_name=name)
        assert m.opt.timestep == preset.timestep
        assert m.opt.impratio == preset.impratio
        assert m.opt.cone == (mujoco.mjtCone.mjCONE_ELLIPTIC if preset.cone == "elliptic" else 0)
        env = gym.make("BertCrawl-v0", physics=name)
        assert env.unwrapped.frame_skip == round(0.02 / preset.timestep)  # 50 Hz control
        env.close()
    with pytest.raises(ValueError, match="physics"):
        gym.make("BertCrawl-v0", physics="exact")
    with pytest.raises(ValueError, match="physics"):
        bm.build_model(physics_name="exact")
