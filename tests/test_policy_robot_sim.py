"""The controller told the env's robot, against MuJoCo (issue 22, items 1 and 3-4).

``CrawlPolicy(robot=R)`` on ``BertCrawl-v0(robot=R)``: its virtual equilibrium (ch. 3) must be
the simulator's statics, and it must walk. Each robot differs from the thesis' Bert where the
controller's model reads it: the later hardware's springs and mass (``hardware_2023``: 2.75
Nm/rad, 3.1 kg), longer legs (0.1 m thigh and shank), and the knee-outside configuration of
thesis ch. 6 (Tab. 2.3's other branch). The nominal controller (the thesis' model) on the
same robots is the counter-check: the same measurements must find it off.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from bert_gym import kinematics as kin
from bert_gym.robot import THESIS, resolve
from policies import CrawlPolicy
from policies.crawl.planner import FR
from policies.harness import run_episode

HARDWARE = {"spring_stiffness": 2.75, "trunk_mass": 2.8}  # the later hardware's k and 3.1 kg
LONG_LEGS = {"thigh_length": 0.1, "shank_length": 0.1}
LONG_LEGS_STIFF = {**LONG_LEGS, "spring_stiffness": 2.75}
KNEE_OUT = {"knee": "outside"}
KNEE_OUT_STIFF = {"knee": "outside", "spring_stiffness": 2.75}
ROBOTS = {"hardware": HARDWARE, "long_legs": LONG_LEGS, "knee_outside": KNEE_OUT_STIFF}

# Statics: after a balancing transition that moves B 1.5 cm back and unloads Fr (a = -1,
# eq. 3.14; thesis Sim. 2), held until t = 5 s. The told controller's model must match what
# MuJoCo measures within these; the nominal controller must miss each by far more.
SHIFT = -0.015  # m, B along x: the CoG inside Fl-Rl-Rr (joint limits kept for every robot)
FORCE_TOL = 0.1  # N, each foot's normal force (of 25-30 N of weight)
TORQUE_TOL = 0.01  # Nm, each spring's torque K (theta - q) (peaks of 0.6-1 Nm)
HEIGHT_TOL = 0.0005  # m, B's height against the desired one


def _stand_and_unload(env_robot: Any, controller_robot: Any) -> dict[str, float]:
    """The errors of the controller's equilibrium against the simulator after the unloading
    transition: max over feet of the normal force (N), over joints of the spring torque (Nm),
    B's height (m), and the unloaded foot's measured normal force (N)."""
    env = gym.make(
        "BertCrawl-v0",
        terrain={"kind": "flat"},
        robot=env_robot,
        command_velocity=0.0,
        time_limit=6.0,
    )
    k = resolve(env_robot).spring_stiffness  # Nm/rad, the simulated springs
    structure = env.unwrapped.observation_structure
    policy = CrawlPolicy(robot=controller_robot)
    obs, info = env.reset(seed=0)
    state = None
    for i in range(250):  # 5 s: Init (1 s), the 2 s transition, 2 s held
        action, state = policy.predict(obs, state)
        if i == 0:
            state[0].balance((SHIFT, 0.0, 0.0, 0.0), leg=FR, a=-1.0, duration=2.0)
        obs, _, terminated, truncated, info = env.step(action)
        assert not (terminated or truncated)
    env.close()
    model = state[0].equilibrium
    tau = k * (obs[structure["motor_angles"]] - obs[structure["joint_angles"]])
    return {
        "force": float(np.max(np.abs(info["contact_forces"] - model.forces[:, 2]))),
        "torque": float(np.max(np.abs(tau - model.tau))),
        "height": abs(float(info["trunk_position"][2]) - float(model.body[2])),
        "unloaded": float(info["contact_forces"][FR]),
    }


@pytest.mark.parametrize("name", list(ROBOTS))
def test_the_told_controller_s_statics_are_the_simulator_s(name: str) -> None:
    told = _stand_and_unload(ROBOTS[name], ROBOTS[name])
    assert told["force"] < FORCE_TOL, told
    assert told["torque"] < TORQUE_TOL, told
    assert told["height"] < HEIGHT_TOL, told
    assert told["unloaded"] < FORCE_TOL, told  # Fr carries nothing, as a = -1 asks
    nominal = _stand_and_unload(ROBOTS[name], None)
    assert nominal["force"] > 10 * FORCE_TOL, nominal
    assert nominal["torque"] > 10 * TORQUE_TOL, nominal


def test_the_thesis_robot_s_statics_are_the_simulator_s_too() -> None:
    """The same measurement on the nominal robot (the tolerances are not loose for it)."""
    errors = _stand_and_unload(None, THESIS)
    assert errors["force"] < FORCE_TOL and errors["torque"] < TORQUE_TOL, errors
    assert errors["height"] < HEIGHT_TOL and errors["unloaded"] < FORCE_TOL, errors


def _walk(robot: Any, seconds: float = 60.0) -> Any:
    env = gym.make("BertCrawl-v0", terrain={"kind": "flat"}, robot=robot, time_limit=seconds)
    trajectory = run_episode(env, CrawlPolicy(robot=robot), seed=0)
    env.close()
    return trajectory


@pytest.mark.parametrize(
    "name, robot",
    [("hardware", HARDWARE), ("knee_outside", KNEE_OUT), ("knee_outside_stiff", KNEE_OUT_STIFF)],
)
def test_the_told_controller_walks_flat_ground(name: str, robot: dict[str, Any]) -> None:
    """60 s on flat ground: at least 0.2 m (the thesis' Bert walks 0.42 m), every lift-off at
    least 2.5 cm inside the support triangle (Def. 4.3; 3 cm planned), no error, no fall."""
    walk = _walk(robot)
    assert not walk.terminated and walk.error == 0
    assert walk.distance >= 0.2
    assert len(walk.margins) >= 16  # four gait cycles
    assert float(np.min(walk.margins)) >= 0.025


def test_the_long_legged_robot_walks_flat_ground_told() -> None:
    """Told, the robot with 0.1 m thigh and shank on the later hardware's 2.75 Nm/rad springs
    walks 0.2 m in 60 s at 2.5 cm or more at every lift-off; the nominal controller (0.08 m
    legs in its model) falls within its first steps."""
    walk = _walk(LONG_LEGS_STIFF)
    assert not walk.terminated and walk.error == 0
    assert walk.distance >= 0.2
    assert len(walk.margins) >= 16 and float(np.min(walk.margins)) >= 0.025
    env = gym.make("BertCrawl-v0", terrain={"kind": "flat"}, robot=LONG_LEGS_STIFF, time_limit=60)
    nominal = run_episode(env, CrawlPolicy(), seed=0)
    env.close()
    assert nominal.terminated or nominal.distance < 0.05


def test_long_legs_on_the_thesis_springs_are_soft_in_roll() -> None:
    """Why the 0.1 m legs need stiffer springs: the trunk's roll mode on its legs
    (:func:`policies.crawl.pace.trunk_modes`, the planar leg stiffness against ``m g h``) at
    the body height of 0.14 m is 0.29 Hz on the thesis' 1.75 Nm/rad (1.68 Hz for the thesis'
    Bert), 1.1 Hz on 2.75 Nm/rad."""
    from policies.crawl import pace

    nominal = pace.trunk_modes(0.14)["roll"]
    soft = pace.trunk_modes(0.14, robot=resolve(LONG_LEGS))["roll"]
    stiff = pace.trunk_modes(0.14, robot=resolve(LONG_LEGS_STIFF))["roll"]
    assert soft < 0.25 * nominal and stiff > 3.0 * soft
    assert soft == pytest.approx(0.29, abs=0.02) and stiff == pytest.approx(1.1, abs=0.05)


@pytest.mark.xfail(
    strict=True,
    reason="on the thesis' springs the 0.1 m legs walk 0.5 m but rock in roll (+-8 deg, the "
    "0.29 Hz roll mode), keep only 2.1 cm at a front lift-off and tip over at t = 51 s",
)
def test_the_long_legged_robot_on_the_thesis_springs_walks_60_s_at_2_5_cm() -> None:
    walk = _walk(LONG_LEGS)
    assert not walk.terminated
    assert float(np.min(walk.margins)) >= 0.025


def test_knee_outside_resets_mirrored_and_fk_is_the_simulator_s() -> None:
    """``robot={"knee": "outside"}``: the knee angles ``q2 - q1`` at reset have the signs of
    ``Robot.knee_signs`` (the mirror of knee inside, Tab. 2.3), the foot sites are where the
    forward kinematics (Tab. 2.2) puts them, and it stands: the controller told the robot
    brings B to its body height and holds it level."""
    robot = resolve(KNEE_OUT)
    inside = resolve(None)
    assert robot.knee_signs == tuple(-s for s in inside.knee_signs)
    env = gym.make("BertCrawl-v0", terrain={"kind": "flat"}, robot=KNEE_OUT, command_velocity=0.0)
    obs, info = env.reset(seed=0)
    data = env.unwrapped.data
    names = ("Fr", "Fl", "Rl", "Rr")
    hip = np.array([data.joint(f"hip_{n}").qpos[0] for n in names])
    knee = np.array([data.joint(f"knee_{n}").qpos[0] for n in names])
    assert np.all(np.sign(knee) == np.array(robot.knee_signs))
    assert np.all(np.abs(knee) > np.radians(60.0))  # clearly bent, not near straight
    q = np.stack([hip, hip + knee], axis=1).ravel()
    trunk = data.body("trunk")
    feet = trunk.xpos + kin.feet_body(q, robot) @ trunk.xmat.reshape(3, 3).T
    sites = np.array([data.site(f"foot_{n}").xpos for n in names])
    np.testing.assert_allclose(feet, sites, atol=1e-9)
    policy = CrawlPolicy(robot=KNEE_OUT)
    for _ in range(150):  # 3 s: Init (1 s), then standing in the controller's equilibrium
        obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
        assert not terminated
    env.close()
    z_des = float(policy.telemetry[0].pose_des[1])  # m, B above the ground (flat: F's z)
    assert abs(float(info["trunk_position"][2]) - z_des) < HEIGHT_TOL
    assert np.all(np.abs(info["trunk_rpy"][:2]) < np.radians(0.1))
