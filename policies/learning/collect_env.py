"""One episode of ``bert-crawl collect`` (:mod:`policies.learning.collect`): the dataset's env,
the expert run until it crosses the course (with the medium tier's action noise), and the
arrays Minari stores.

The episode is run by :func:`policies.harness.run_episode` and ended and classified exactly as
``bert-crawl evaluate`` ends and classifies one (:func:`policies.evaluation.episodes.
stop_condition`, :func:`policies.evaluation.records.classify`): at the course's crossing goal,
a fall, a controller stop or the time limit. A :class:`Recorder` wrapper between the harness
and the env adds the noise, records what was applied and adds the expert's telemetry to the
infos.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from policies.usage import UsageError

SUITE_ENV_ID = "BertCrawlSuite-v0"  # id of the dataset's env spec (not in gym's registry)
SUITE_ENTRY_POINT = "bert_gym.wrappers:make_suite_env"  # a suite by name
SPECS_ENTRY_POINT = "policies.learning.collect_env:make_specs_env"  # a suite file's specs
NOISE_STREAM = 1  # the medium tier's noise: np.random.default_rng([episode seed, NOISE_STREAM])
# per-step infos of the expert (at reset, with no action yet: phase and leg -1, planned values 0,
# ``expert_action`` zeros, added per reset); ``expert_leg`` is the selected leg
# (``policies.crawl.planner`` FR, FL, RL, RR = 0-3) and ``expert_action`` the expert's own
# command (rad) before the medium tier's noise: the phase, leg and action labels of a learner
# (``policies.learning.sequence``)
EXPERT_INFOS: dict[str, Any] = {
    "expert_phase": -1,
    "expert_leg": -1,
    "planned_speed": 0.0,
    "planned_margin": 0.0,
}


def make_specs_env(
    terrain_specs: list[dict[str, Any]], resample_terrain_seed: bool = True, **base_kwargs: Any
) -> gym.Env:
    """:func:`bert_gym.wrappers.make_suite_env` for a suite given as its list of terrain specs
    (a JSON suite file's): BertCrawl-v0 whose terrain is one of ``terrain_specs`` per episode."""
    from bert_gym.env import BertCrawlEnv
    from bert_gym.wrappers import SuiteTerrainWrapper

    specs = [dict(spec) for spec in terrain_specs]
    env = BertCrawlEnv(terrain=specs[0], fixed_terrain=True, **base_kwargs)
    return SuiteTerrainWrapper(env, specs, resample_terrain_seed)


COLLECTOR_ARGUMENTS: tuple[str, ...] = (  # env arguments env_spec_for sets itself
    "terrain_suite",
    "terrain_specs",
    "resample_terrain_seed",
    "time_limit",
    "terminate_on_success",
)


def check_collector_kwargs(env_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """``--env-kwargs`` of ``collect`` as a dict; UsageError for the collector's own ones."""
    extra = dict(env_kwargs or {})
    owned = sorted(set(extra) & set(COLLECTOR_ARGUMENTS))
    if owned:
        raise UsageError(f"--env-kwargs: {owned} are the collector's own arguments")
    return extra


def env_spec_for(
    suite: str | list[dict[str, Any]],
    time_limit: float,
    env_kwargs: dict[str, Any] | None = None,
):
    """The :class:`gymnasium.envs.registration.EnvSpec` stored with the dataset: a suite name
    goes to ``make_suite_env(terrain_suite=...)``, a suite file's specs to
    :func:`make_specs_env`; each episode on a fresh terrain seed of its entry. ``env_kwargs``
    (``--env-kwargs``, e.g. a randomisation of the robot) join the env's arguments; the ones
    the collector sets itself are refused (UsageError)."""
    from gymnasium.envs.registration import EnvSpec

    from bert_gym.registration import max_episode_steps

    # an episode ends (terminated) where the trunk crosses, as its recorded end replays
    common = {
        **check_collector_kwargs(env_kwargs),
        "resample_terrain_seed": True,
        "time_limit": float(time_limit),
        "terminate_on_success": True,
    }
    steps = max_episode_steps(time_limit)
    if isinstance(suite, str):
        kwargs = {"terrain_suite": suite, **common}
        return EnvSpec(
            id=SUITE_ENV_ID, entry_point=SUITE_ENTRY_POINT, kwargs=kwargs, max_episode_steps=steps
        )
    kwargs = {"terrain_specs": [dict(spec) for spec in suite], **common}
    return EnvSpec(
        id=SUITE_ENV_ID, entry_point=SPECS_ENTRY_POINT, kwargs=kwargs, max_episode_steps=steps
    )


@dataclass(frozen=True)
class EpisodeJob:
    """One episode to collect: episode ``slot`` of the dataset, its ``attempt``-th try."""

    suite: str | list[dict[str, Any]]  # a suite name, or the specs of a suite file
    time_limit: float  # s
    seed: int  # of env.reset (the terrain seed is drawn from it) and of the action noise
    terrain_index: int  # the suite entry, reset option "terrain_index"
    goal: float = math.inf  # m of trunk travel that crosses the course (crossing_goal)
    action_noise: float = 0.0  # rad, std of the Gaussian added to every expert action
    slot: int = 0
    attempt: int = 0
    env_kwargs: dict[str, Any] = field(default_factory=dict)  # --env-kwargs (env_spec_for)


def _finite(value: float) -> float:
    value = float(value)
    return value if math.isfinite(value) else 0.0


class Recorder(gym.Wrapper):
    """Records an episode for Minari: resets with ``options``, adds N(0, ``noise``) rad to
    every action (clipped to the action space; the noisy action is what is applied and
    recorded) and adds the expert's telemetry of that action to the step's info."""

    def __init__(
        self, env: gym.Env, policy: Any, options: dict[str, Any], noise: float, seed: int
    ) -> None:
        super().__init__(env)
        self._policy = policy
        self._options = dict(options)
        self._noise = float(noise)
        self._rng = np.random.default_rng([seed, NOISE_STREAM])
        space = env.action_space
        self._low, self._high = space.low, space.high
        self.observations: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.rewards: list[float] = []
        self.terminations: list[bool] = []
        self.truncations: list[bool] = []
        self.infos: list[dict[str, Any]] = []

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=self._options)
        self.observations = [obs]
        no_action = np.zeros(self.action_space.shape, dtype=np.float32)
        self.infos = [{**info, **EXPERT_INFOS, "expert_action": no_action}]
        self.actions, self.rewards, self.terminations, self.truncations = [], [], [], []
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        applied = np.array(action, dtype=np.float32)
        if self._noise > 0:
            noisy = applied + self._rng.normal(0.0, self._noise, applied.shape)
            applied = np.clip(noisy, self._low, self._high).astype(np.float32)
        tel = self._policy.telemetry[0]
        expert = {
            "expert_phase": int(tel.phase),
            "expert_leg": int(tel.selected_leg),
            "expert_action": np.array(action, dtype=np.float32),
            "planned_speed": _finite(tel.planned_speed),
            "planned_margin": _finite(tel.planned_sm),
        }
        obs, reward, terminated, truncated, info = self.env.step(applied)
        self.observations.append(obs)
        self.actions.append(applied)
        self.rewards.append(float(reward))
        self.terminations.append(bool(terminated))
        self.truncations.append(bool(truncated))
        self.infos.append({**info, **expert})
        return obs, reward, terminated, truncated, info


def stack_infos(infos: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    """List of T+1 infos -> dict of (T+1, ...) arrays, numeric keys only (the terrain spec goes
    to the metadata). Minari needs every key at every step: a key missing anywhere raises."""
    keys = [k for k, v in infos[0].items() if not isinstance(v, dict | str)]
    for t, info in enumerate(infos):
        missing = set(keys) - set(info)
        if missing:
            raise ValueError(f"info of step {t} lacks {sorted(missing)}")
    return {k: np.stack([np.asarray(info[k]) for info in infos]) for k in keys}


def collect_episode(job: EpisodeJob) -> dict[str, Any]:
    """Run the expert for one episode until it crosses (or falls, stops, times out). Returns
    the arrays of a :class:`minari.data_collector.EpisodeBuffer`, the terrain spec and the
    outcome (``crossed``, ``status``, ``reason``, ``distance`` m, ``sim_time`` s)."""
    from policies.crawl.policy import CrawlPolicy
    from policies.evaluation.episodes import stop_condition
    from policies.evaluation.records import classify
    from policies.harness import run_episode

    options = {"terrain_index": int(job.terrain_index)}
    policy = CrawlPolicy()
    env = gym.make(env_spec_for(job.suite, job.time_limit, job.env_kwargs))
    rec = Recorder(env, policy, options, job.action_noise, job.seed)
    try:
        traj = run_episode(rec, policy, seed=job.seed, until=stop_condition(policy, job.goal))
    finally:
        rec.close()
    status, reason = classify(traj, job.goal)
    truncations = np.asarray(rec.truncations, dtype=bool)
    if not (rec.terminations[-1] or truncations[-1]):
        truncations[-1] = True  # ended by the collector (crossed, or the expert stopped)
    return {
        "seed": int(job.seed),
        "options": options,
        "slot": job.slot,
        "attempt": job.attempt,
        "goal": float(job.goal),
        "action_noise": float(job.action_noise),
        "terrain": rec.infos[0]["terrain"],
        "crossed": status == "success",
        "status": status,
        "reason": reason,
        "distance": float(traj.distance),
        "sim_time": float(traj.sim_time),
        "observations": np.stack(rec.observations),
        "actions": np.stack(rec.actions),
        "rewards": np.asarray(rec.rewards, dtype=np.float64),
        "terminations": np.asarray(rec.terminations, dtype=bool),
        "truncations": truncations,
        "infos": stack_infos(rec.infos),
    }
