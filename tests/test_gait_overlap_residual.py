"""The gait-level residual's fourth entry: overlapped phases requested at any pace (issue 12),
its validation, the train CLI's options for it, and how lift-offs in Move CoG are counted."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers the envs)
from policies import cli
from policies.crawl import pace, planner
from policies.crawl.fsm import Error
from policies.crawl.params import GaitParams
from policies.crawl.policy import CrawlPolicy
from policies.harness import run_episode
from policies.learning import train
from policies.learning.residual import make_residual_env

TILES = {"kind": "tiles", "seed": 5, "max_height": 0.012}


def test_overlap_request_is_validated_and_neutral_at_zero() -> None:
    assert pace.check_request({"overlap": 0.0, "speed": 1.0}) == {}
    assert pace.check_request({"overlap": 0.6}) == {"overlap": 0.6}
    for bad in (-0.1, 1.5, True, "x"):
        with pytest.raises(ValueError, match=r"request_gait overlap must be in \[0, 1\]"):
            pace.check_request({"overlap": bad})
    # on the measured plateau: unload 0.75-0.9, load 0.5
    values = pace.requested_values({}, GaitParams(), {"overlap": 0.6})
    assert values == {"unload_overlap": 0.84, "load_overlap": 0.5}
    assert pace.requested_values({}, GaitParams(), {"overlap": 1e-9})["unload_overlap"] == 0.75
    # never below what the pace has
    values = pace.requested_values({"load_overlap": 0.7}, GaitParams(), {"overlap": 1.0})
    assert values == {"unload_overlap": 0.9, "load_overlap": 0.7}


def test_fourth_entry_zero_is_the_expert_and_positive_overlaps_the_phases() -> None:
    """On 12 mm tiles (uneven: the expert's pace has no overlap), ``g3 = 0`` walks exactly as
    the three-entry gait residual at zero; ``g3 = 0.6`` makes the controller walk with both
    overlaps on the plateau (unload 0.84, load 0.5) from its next Stance, and covers more
    ground in the same 40 s."""

    def walk(env, action, steps=2000):
        env.reset(seed=3)
        infos = [env.step(action)[-1] for _ in range(steps)]
        return infos, env.get_wrapper_attr("expert_controller").params

    kwargs = dict(terrain=TILES, time_limit=60.0, gait_residual=True, joint_residual=False)
    three = make_residual_env(**kwargs)
    four = make_residual_env(**kwargs, gait_overlap=True)
    assert four.action_space.shape == (4,)
    ref, _ = walk(three, np.zeros(3, dtype=np.float32))
    same, params = walk(four, np.zeros(4, dtype=np.float32))
    np.testing.assert_array_equal(
        [i["trunk_position"] for i in ref], [i["trunk_position"] for i in same]
    )
    assert params.unload_overlap == 0.0 and params.load_overlap == 0.0
    fast, params = walk(four, np.array([0, 0, 0, 0.6], dtype=np.float32))
    assert params.unload_overlap == 0.84 and params.load_overlap == 0.5
    assert fast[-1]["distance"] > 1.1 * same[-1]["distance"]
    assert four.get_wrapper_attr("gait_factors")(np.array([0, 0, 0, -0.5]))["overlap"] == 0.0
    with pytest.raises(ValueError, match="gait_overlap needs gait_residual=True"):
        make_residual_env(terrain="flat", gait_overlap=True)


def test_a_request_back_to_neutral_gives_the_pace_its_values_back() -> None:
    """``g3 > 0`` for a while, then ``g3 <= 0`` (a neutral request): from the next Stance on the
    controller walks with its pace's overlaps again (0 on flat ground, where the pace stays the
    same), not with the last request's."""
    env = make_residual_env(
        terrain="flat", time_limit=60.0, gait_residual=True, joint_residual=False, gait_overlap=True
    )
    env.reset(seed=3)
    controller = env.get_wrapper_attr("expert_controller")
    for _ in range(600):
        env.step(np.array([0, 0, 0, 0.6], dtype=np.float32))
    assert controller.params.unload_overlap == 0.84
    for _ in range(600):
        env.step(np.array([0, 0, 0, -0.5], dtype=np.float32))
    assert controller.params.unload_overlap == 0.0 and controller.params.load_overlap == 0.0
    paced = pace.pace(controller.telemetry.command)  # the pace's values, no request's
    expected = pace.pace_values(paced, controller.pinned)
    assert {k: getattr(controller.params, k) for k in expected} == expected


def test_liftoffs_in_an_overlapped_move_cog_count_as_the_steps_lift_offs() -> None:
    """With Unload begun during Move CoG the stepping foot leaves the ground before Move CoG
    ends: the harness records those lift-offs (with their true margin) as the step's, not as
    unplanned losses of contact. One per step: about as many lift-offs as steps."""
    env = gym.make("BertCrawl-v0", time_limit=30.0)
    policy = CrawlPolicy(follow_command=False, unload_overlap=0.8, load_overlap=0.5)
    traj = run_episode(env, policy, seed=0)
    steps = policy.telemetry[0].step_count
    assert steps >= 8
    assert abs(len(traj.liftoffs) - steps) <= 1
    assert not traj.unplanned_contact_losses
    assert traj.margins.min() > 0.02  # m, statically stable at every lift-off


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--gait-overlap"], "--gait-overlap needs --gait"),
        (["--gait", "only", "--gait-init", "[0, 0]"], "--gait-init must be a JSON list of 3"),
        (["--gait", "only", "--gait-overlap", "--gait-init", "[0, 0, 0, 2]"], "in [-1, 1]"),
        (["--gait", "only", "--gait-init", "[0, 0, 0]", "--algo", "sac"], "--algo ppo"),
        (["--gait", "only", "--stop-penalty", "-1"], "--stop-penalty must be a number >= 0"),
    ],
)
def test_bad_gait_options_fail_with_one_line(argv, message, tmp_path: Path, capsys) -> None:
    code = cli.main(["train", "--out", str(tmp_path / "x"), *argv])
    err = capsys.readouterr().err
    assert code == cli.EXIT_USAGE
    assert message in err and len(err.strip().splitlines()) == 1


def test_gait_init_sets_the_initial_mean_of_the_gait_entries() -> None:
    kwargs = train.env_kwargs_for(True, 5.0, gait="only") | {"gait_overlap": True}
    vec = train.make_vec_env("BertCrawlResidual-v0", kwargs, "smoke", 1, 0)
    try:
        model = train.build_model("ppo", vec, True, 0, None, [0.1, 0.0, -0.2, 0.6])
        action, _ = model.predict(vec.reset(), deterministic=True)
        np.testing.assert_allclose(action[0], [0.1, 0.0, -0.2, 0.6], atol=2e-3)
    finally:
        vec.close()


def test_a_residual_is_counted_by_the_inner_experts_phases_like_the_expert() -> None:
    """A zero residual on 10 mm stairs: the harness sorts its lift-offs and other losses of
    contact by the inner expert's phases, so both lists equal the expert's own."""

    class Zero:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros(8, dtype=np.float32), state

    stairs = {"kind": "stairs", "seed": 504, "rise": 0.01, "n_steps": 2}
    residual = run_episode(make_residual_env(terrain=stairs, time_limit=60.0), Zero(), seed=0)
    expert = run_episode(gym.make("BertCrawl-v0", terrain=stairs, time_limit=60.0), None, seed=0)
    assert len(expert.liftoffs) >= 15 and expert.unplanned_contact_losses
    np.testing.assert_array_equal(residual.margins, expert.margins)
    assert [r["margin"] for r in residual.unplanned_contact_losses] == [
        r["margin"] for r in expert.unplanned_contact_losses
    ]


def test_a_controller_stop_costs_the_stop_penalty(monkeypatch: pytest.MonkeyPatch) -> None:
    """GaitStepWrapper: the decision in which the expert stops with an error is terminated and
    its reward is lowered by ``stop_penalty``; no other decision is. The stop is a closed band
    (error 1): after three decisions Move CoG has no plan anywhere."""
    rewards = {}
    for penalty in (0.0, 500.0):
        env = make_residual_env(
            terrain="flat", time_limit=30.0, gait_residual=True, joint_residual=False,
            per_gait_step=True, stop_penalty=penalty,
        )  # fmt: skip
        env.reset(seed=0)
        out = [env.step(np.zeros(3, dtype=np.float32))[1:3] for _ in range(3)]
        with monkeypatch.context() as closed:
            closed.setattr(planner, "plan_move", lambda *args, **kwargs: None)
            out.append(env.step(np.zeros(3, dtype=np.float32))[1:3])
        assert env.get_wrapper_attr("expert_controller").telemetry.error == Error.HEIGHT_LIMITS
        rewards[penalty] = out
    assert [t for _, t in rewards[500.0]] == [False, False, False, True]
    for (r0, _), (r1, _) in zip(rewards[0.0][:3], rewards[500.0][:3], strict=True):
        assert r0 == r1
    assert rewards[500.0][3][0] == pytest.approx(rewards[0.0][3][0] - 500.0)
