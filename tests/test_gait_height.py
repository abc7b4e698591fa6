"""The body height in Alg. 3's band as a gait-level residual entry (issue 12, item 2): the
planner's ``height_fraction``, the controller walking higher in the simulator, the ``height``
request, the residual env's height entry and the train CLI's ``--gait-height``."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers the envs)
from bert_gym import robot
from policies import CrawlPolicy, cli, saved
from policies.crawl import pace, planner
from policies.crawl.gait import CrawlController, Phase
from policies.crawl.params import GaitParams
from policies.learning.residual import make_residual_env

GAIT_ONLY = dict(gait_residual=True, joint_residual=False)


def _rectangle() -> np.ndarray:
    feet = robot.SHOULDER_POSITIONS.copy()
    feet[:, 2] = robot.FOOT_RADIUS
    return feet


def _landing(x: float, pitch: float) -> np.ndarray:
    return np.array([x - 0.12, -0.09, robot.FOOT_RADIUS - 0.005])


def test_plan_move_puts_the_body_at_the_fraction_of_the_band() -> None:
    """0 is the thesis' middle of Alg. 3's band (§4.4.4) exactly, as the steps of the plan
    compute it; +-0.5 puts z a quarter of the band above or below it, inside the band."""
    feet, psi, leg = _rectangle(), np.zeros(4), planner.RR
    args = (feet, psi, leg, 0.0, 0.13, 0.03, (0.0, 0.0), _landing)
    # the thesis' plan, step by step: shift for the margin, Alg. 3's band there, its middle
    x1, _ = planner.shift_for_margin(feet, leg, 0.0, 0.13, 0.03, psi)
    band = planner.body_height_limits(feet, x1, extra=((leg, _landing(x1, 0.0)),))
    x2, margin = planner.shift_for_margin(feet, leg, x1, band.middle, 0.03, psi)
    default = planner.plan_move(*args)
    zero = planner.plan_move(*args, height_fraction=0.0)
    assert default is not None and zero == default
    assert (zero.z, zero.x, zero.margin) == (band.middle, x2, margin)  # bit for bit
    width = band.z_max - band.z_min
    assert width > 0.01  # m: the quarter below is 2.5 mm or more
    for fraction in (0.5, -0.5):
        plan = planner.plan_move(*args, height_fraction=fraction)
        assert plan is not None
        assert plan.z == pytest.approx(band.middle + fraction * width / 2, abs=1e-9)
        assert abs(plan.z - zero.z) == pytest.approx(width / 4, abs=1e-9)
        assert plan.limits.z_min <= plan.z <= plan.limits.z_max
        assert plan.margin == pytest.approx(0.03, abs=1e-4)


def test_height_fraction_is_validated() -> None:
    assert GaitParams().height_fraction == 0.0
    assert GaitParams(height_fraction=-0.8).height_fraction == -0.8
    for bad in (0.81, -0.9, "x"):
        with pytest.raises(ValueError, match=r"height_fraction must be in \[-0.8, 0.8\]"):
            GaitParams(height_fraction=bad)


def _walk(policy: CrawlPolicy, seconds: float = 20.0) -> dict[str, float]:
    """Mean measured and desired z_b in Stance after the first four steps (m), on flat ground."""
    env = gym.make("BertCrawl-v0", time_limit=seconds + 5.0)
    obs, info = env.reset(seed=0)
    z_b = env.unwrapped.observation_structure["task_coordinates"].start + 1
    measured, observed, desired = [], [], []
    for _ in range(int(seconds * 50)):
        action, _ = policy.predict(obs)
        t = policy.telemetry[0]  # what the controller wanted for this tick
        obs, _, terminated, truncated, info = env.step(action)
        if t.phase == Phase.STANCE and t.step_count >= 4:
            measured.append(info["height_above_terrain"])
            observed.append(obs[z_b])
            desired.append(t.task_des[1])  # pose_des z above the mapped soles
        assert not (terminated or truncated)
    env.close()
    return {
        "measured": float(np.mean(measured)),
        "observed": float(np.mean(observed)),
        "desired": float(np.mean(desired)),
        "distance": float(info["distance"]),
        "steps": policy.telemetry[0].step_count,
        "error": policy.telemetry[0].error,
    }


def test_the_controller_walks_higher_by_the_planned_difference() -> None:
    """20 s on flat ground at the default command (the fastest pace: Alg. 3's band is ~5.5 mm
    wide, so 0.5 plans ~1.2 mm higher). In Stance the trunk (``height_above_terrain`` and the
    observation's z_b) is higher than the thesis controller's by the planned difference
    (``telemetry.task_des`` z_b, i.e. pose_des z above the mapped soles) within 30 %, and the
    walk covers as much ground (measured: 1.18 mm higher for 1.22 mm planned)."""
    thesis = _walk(CrawlPolicy())
    high = _walk(CrawlPolicy(height_fraction=0.5))
    planned = high["desired"] - thesis["desired"]
    assert planned > 0.0008  # m
    for key in ("measured", "observed"):
        assert high[key] - thesis[key] == pytest.approx(planned, rel=0.3)
    assert high["error"] == 0 and high["steps"] >= 6
    assert high["distance"] > 0.9 * thesis["distance"] > 0.08  # m


def test_height_request_is_validated_and_neutral_at_zero() -> None:
    assert "height" in pace.GAIT_REQUEST_FIELDS and "height_fraction" not in pace.PACE_FIELDS
    assert pace.check_request({"height": 0.0, "overlap": 0.0}) == {}
    assert pace.check_request({"height": -0.5}) == {"height": -0.5}
    for bad in (1.5, -1.01, True, "x"):
        with pytest.raises(ValueError, match=r"request_gait height must be in \[-1, 1\]"):
            pace.check_request({"height": bad})
    with pytest.raises(ValueError, match=r"height must be in \[-1, 1\]"):
        CrawlController().request_gait(height=1.5)
    # the overlap's message is unchanged
    with pytest.raises(ValueError, match=r"request_gait overlap must be in \[0, 1\]"):
        pace.check_request({"overlap": -0.1})
    values = pace.requested_values({"step_length": 0.08}, GaitParams(), {"height": 1.0})
    assert values == {"step_length": 0.08, "height_fraction": pace.HEIGHT_REQUEST_RANGE}
    assert pace.HEIGHT_REQUEST_RANGE == 0.8
    assert pace.requested_values({}, GaitParams(), {"height": -0.5}) == {"height_fraction": -0.4}
    assert pace.requested_values({}, GaitParams(), {}) == {}
    with pytest.raises(ValueError, match="pinned must name pace parameters"):
        CrawlController(pinned=("height_fraction",))
    assert CrawlPolicy(height_fraction=0.5).pinned == frozenset()


def test_height_entry_zero_is_the_expert_bit_for_bit() -> None:
    """The height entry comes after the overlap entry; with all entries 0 the residual env
    commands exactly what the expert commands in the plain env (600 ticks: Init, Stance and
    the first two steps, both planned through Move CoG)."""
    plain = gym.make("BertCrawl-v0", time_limit=20.0)
    expert = CrawlPolicy()
    obs, _ = plain.reset(seed=2)
    reference = []
    for _ in range(600):
        action, state = expert.predict(obs)
        reference.append(action)
        obs, *_ = plain.step(action)
    assert expert.telemetry[0].step_count >= 2
    for extra, size in (({}, 4), ({"gait_overlap": True}, 5)):
        env = make_residual_env(
            terrain="flat", time_limit=20.0, **GAIT_ONLY, gait_height=True, **extra
        )
        assert env.action_space.shape == (size,)
        env.reset(seed=2)
        infos = [env.step(np.zeros(size, dtype=np.float32))[-1] for _ in range(600)]
        expert_actions = np.array([i["expert_action"] for i in infos])
        np.testing.assert_array_equal(expert_actions, np.array(reference, dtype=np.float64))
        bounds = plain.action_space  # the applied action is the expert's, clipped to them
        np.testing.assert_array_equal(
            np.array([i["applied_action"] for i in infos]),
            np.clip(expert_actions, bounds.low, bounds.high),
        )
        assert env.get_wrapper_attr("expert_controller").params == state[0].params
        env.close()
    both = make_residual_env(terrain="flat", gait_residual=True, gait_height=True)
    assert both.action_space.shape == (8 + 4,)
    both.close()


def test_each_gait_entry_is_read_by_its_own_index() -> None:
    five = make_residual_env(terrain="flat", **GAIT_ONLY, gait_overlap=True, gait_height=True)
    factors = five.get_wrapper_attr("gait_factors")(np.array([0.0, 0.0, 0.0, 0.6, -0.5]))
    assert factors["overlap"] == pytest.approx(0.6) and factors["height"] == -0.5
    factors = five.get_wrapper_attr("gait_factors")(np.array([-1.0, 0.0, 0.0, -0.5, 0.25]))
    assert factors == {"speed": 0.5, "sm_threshold": 1.0, "step_length": 1.0} | {
        "overlap": 0.0,
        "height": 0.25,
    }
    four = make_residual_env(terrain="flat", **GAIT_ONLY, gait_height=True)
    factors = four.get_wrapper_attr("gait_factors")(np.array([0.0, 0.0, 0.0, 2.0]))
    assert factors == {"speed": 1.0, "sm_threshold": 1.0, "step_length": 1.0, "height": 1.0}
    for env in (five, four):
        env.close()


def test_a_full_height_entry_raises_the_body_from_the_next_stance() -> None:
    """``height = +1``: the controller still walks with the thesis' middle of the band during
    Init, takes ``height_fraction`` 0.8 at its first Stance tick (with the pace, which neither
    pins nor resets it) and keeps it; the trunk in Stance is higher than with 0."""
    stance_heights = {}
    for g in (0.0, 1.0):
        env = make_residual_env(terrain="flat", time_limit=30.0, **GAIT_ONLY, gait_height=True)
        env.reset(seed=0)
        controller = env.get_wrapper_attr("expert_controller")
        action = np.array([0.0, 0.0, 0.0, g], dtype=np.float32)
        heights, fractions = [], []
        for _ in range(1000):
            phase = controller.phase
            fractions.append((phase, controller.params.height_fraction))
            info = env.step(action)[-1]
            if info["expert_phase"] == Phase.STANCE and controller.telemetry.step_count >= 4:
                heights.append(info["height_above_terrain"])
        assert all(f == 0.0 for p, f in fractions if p == Phase.INIT)
        after = [f for p, f in fractions if p != Phase.INIT]
        assert after[1:] == [0.8 * g] * (len(after) - 1)  # set in the first Stance tick
        assert controller.params.step_length == 0.08  # the pace's stride came with it
        assert controller.telemetry.step_count >= 6 and controller.telemetry.error == 0
        stance_heights[g] = float(np.mean(heights))
        env.close()
    assert stance_heights[1.0] - stance_heights[0.0] > 0.001  # m (band ~5.5 mm: ~2 mm)


@pytest.mark.parametrize(
    ("extra", "name"),
    [({"gait_height": True}, "gait_height"), ({"gait_overlap": True}, "gait_overlap")],
)
def test_height_entry_needs_the_gait_residual(extra, name) -> None:
    with pytest.raises(ValueError, match=f"{name} needs gait_residual=True"):
        make_residual_env(terrain="flat", **extra)
    with pytest.raises(ValueError, match="gait_height must be a bool"):
        make_residual_env(terrain="flat", gait_residual=True, gait_height=1)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--gait-height"], "--gait-height needs --gait with or only"),
        (["--gait-overlap", "--gait-height"], "--gait-overlap needs --gait"),
        (["--gait", "only", "--gait-height", "--gait-init", "[0, 0, 0]"], "JSON list of 4"),
        (
            ["--gait", "with", "--gait-overlap", "--gait-height", "--gait-init", "[0, 0, 0, 0]"],
            "JSON list of 5",
        ),
    ],
)
def test_bad_gait_height_options_fail_with_one_line(argv, message, tmp_path, capsys) -> None:
    code = cli.main(["train", "--out", str(tmp_path / "x"), *argv])
    err = capsys.readouterr().err
    assert code == cli.EXIT_USAGE == 2
    assert message in err and len(err.strip().splitlines()) == 1


def test_gait_height_trains_and_the_sidecar_rebuilds_the_env(tmp_path: Path) -> None:
    """``--gait only --gait-height``: four gait entries, ``--gait-init`` of length 4 sets their
    initial mean, and the sidecar's env_kwargs rebuild the four-entry env."""
    out = tmp_path / "height"
    hp = {"n_steps": 8, "batch_size": 8, "n_epochs": 1, "net_arch": [16], "log_std_init": -1}
    argv = ["train", "--gait", "only", "--gait-height", "--gait-init", "[0, 0, 0, 0.5]"]
    argv += ["--suite", "smoke", "--timesteps", "8", "--time-limit", "10", "--eval-entries"]
    argv += ["0", "--hp", json.dumps(hp), "--out", str(out), "--no-progress"]
    assert cli.main(argv) == 0
    model, meta = saved.load_model(out / "model.zip")
    assert meta["env_kwargs"]["gait_height"] is True and "gait_overlap" not in meta["env_kwargs"]
    env = gym.make(meta["env_id"], terrain="flat", **meta["env_kwargs"])
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (4,)
    assert set(env.get_wrapper_attr("gait_factors")(action)) == {
        "speed",
        "sm_threshold",
        "step_length",
        "height",
    }
    assert action[3] == pytest.approx(0.5, abs=0.05)  # 8 steps barely move the mean
    env.close()
