"""Env wrappers of BertCrawl-v0 that need no controller.

:class:`SuiteTerrainWrapper` draws a terrain from a :func:`terrains.suite` per episode, from the
episode's RNG: it writes the height map through the base env's public
:meth:`~bert_gym.env.BertCrawlEnv.set_heightfield` *before* the base reset, with the base env
built with ``fixed_terrain=True`` so that its reset keeps that map. The initial state and the
reset ``info`` are therefore computed on the chosen terrain. ``BertCrawlSuite-v0`` is
:func:`make_suite_env`.

:class:`ObservationHistory` gives a memoryless learner the last few observations, newest first,
so that the first 38 entries stay BertCrawl-v0's observation (what the harness and the expert
read) and the rest show where the motors are heading.

:class:`MotorDeltaAction` makes the action a change of the motor angles the observation reports
(``theta_des = theta + scale * a``), so that a learner predicts what the expert changes rather
than copying the motor angles it sees (the copycat problem of cloning from observation
histories: the command differs from the measured motor angles by 9 mrad at the median).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

import terrains
from bert_gym import observation
from bert_gym.env import BertCrawlEnv
from terrains.params import check_number

_MOTORS = observation.STRUCTURE["motor_angles"]


def _difficulty(entry: dict[str, Any]) -> float:
    """Difficulty of a suite entry in [0, 1]; entries without one (flat ground) count as 0."""
    return float(entry.get("difficulty", 0.0))


def _is_int(value: Any) -> bool:
    """An integer that is not a bool (``True`` is not index 1)."""
    return isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)


class SuiteTerrainWrapper(gym.Wrapper):
    """Draw each episode's terrain from a terrain suite (uniformly among the entries whose
    difficulty is at most ``max_difficulty``), from the wrapper's RNG seeded at ``reset(seed)``.

    ``resample_seed=True`` keeps each entry's kind and parameters but draws a fresh terrain
    seed per episode (training), so the suite's own seeded entries stay held out for evaluation;
    ``False`` uses the entries as they are. :meth:`set_max_difficulty` moves a curriculum on
    (callable through ``VecEnv.env_method``). ``reset(options={"terrain_index": i})`` takes
    entry ``i`` of the suite instead (whatever the ceiling), e.g. to cover a suite evenly when
    collecting data. The chosen spec is ``info["terrain"]``.
    """

    def __init__(
        self,
        env: gym.Env,
        suite: str | Sequence[dict[str, Any]],
        resample_seed: bool = True,
        max_difficulty: float = 1.0,
    ) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, BertCrawlEnv):
            raise ValueError("SuiteTerrainWrapper needs a BertCrawl-v0 environment inside")
        self._entries = (
            terrains.suite(suite) if isinstance(suite, str) else [dict(e) for e in suite]
        )
        if not self._entries:
            raise ValueError("terrain suite is empty")
        if not isinstance(resample_seed, bool):
            raise ValueError(f"resample_seed must be a bool, got {resample_seed!r}")
        self._resample = resample_seed
        self._rng = np.random.default_rng()
        self.set_max_difficulty(max_difficulty)

    def set_max_difficulty(self, max_difficulty: float) -> None:
        """Allow only entries with difficulty <= ``max_difficulty`` (in [0, 1]) from now on."""
        real = isinstance(max_difficulty, int | float) and not isinstance(max_difficulty, bool)
        if not real or not 0.0 <= max_difficulty <= 1.0:  # True is not a difficulty
            raise ValueError(f"max_difficulty must be a number in [0, 1], got {max_difficulty!r}")
        self._max_difficulty = float(max_difficulty)
        self._allowed = [e for e in self._entries if _difficulty(e) <= self._max_difficulty + 1e-12]
        if not self._allowed:  # always keep the easiest entries
            easiest = min(_difficulty(e) for e in self._entries)
            self._allowed = [e for e in self._entries if _difficulty(e) == easiest]

    @property
    def max_difficulty(self) -> float:
        """The curriculum's current difficulty ceiling, in [0, 1]."""
        return self._max_difficulty

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        options = dict(options or {})
        index = options.pop("terrain_index", None)
        if index is None:
            spec = dict(self._allowed[int(self._rng.integers(len(self._allowed)))])
        elif _is_int(index) and 0 <= index < len(self._entries):
            spec = dict(self._entries[int(index)])
        else:
            raise ValueError(
                f"options['terrain_index'] must be an int in [0, {len(self._entries)}), "
                f"got {index!r}"
            )
        if self._resample:
            spec["seed"] = int(self._rng.integers(0, 2**31 - 1))
        self.env.unwrapped.set_heightfield(terrains.from_spec(spec), spec)
        return self.env.reset(seed=seed, options=options or None)


MAX_HISTORY = 64  # observations an ObservationHistory may hold


def check_history(length: int) -> int:
    """``length`` if it is an integer in [1, :data:`MAX_HISTORY`]; ValueError naming it else."""
    if isinstance(length, bool) or not isinstance(length, int) or not 1 <= length <= MAX_HISTORY:
        raise ValueError(f"history must be an integer in [1, {MAX_HISTORY}], got {length!r}")
    return length


def stack_history(frames: np.ndarray, length: int) -> np.ndarray:
    """``frames`` (T, d) of one episode as :class:`ObservationHistory` returns them: row ``t``
    is frames t, t-1, ..., t-length+1, the first frame repeated before the start."""
    check_history(length)
    frames = np.asarray(frames)
    idx = np.arange(len(frames))[:, None] - np.arange(length)[None, :]
    return frames[np.clip(idx, 0, None)].reshape(len(frames), -1)


class ObservationHistory(gym.ObservationWrapper):
    """The last ``length`` observations, newest first, as one flat vector of
    ``length * base_size`` entries (the episode's first observation repeated until there are
    enough). ``length`` 1 is the base observation itself."""

    def __init__(self, env: gym.Env, length: int) -> None:
        super().__init__(env)
        check_history(length)
        base = env.observation_space
        if not isinstance(base, gym.spaces.Box) or len(base.shape) != 1:
            raise ValueError("ObservationHistory needs a flat Box observation space")
        self.length = length
        self.observation_space = gym.spaces.Box(
            np.tile(base.low, length), np.tile(base.high, length), dtype=base.dtype
        )
        self._frames = np.zeros((length, base.shape[0]), dtype=base.dtype)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._frames[:] = obs
        return self._frames.reshape(-1).copy(), info

    def observation(self, observation: np.ndarray) -> np.ndarray:
        self._frames[1:] = self._frames[:-1].copy()
        self._frames[0] = observation
        return self._frames.reshape(-1).copy()


class MotorDeltaAction(gym.Wrapper):
    """Action ``a`` in ``[-1, 1]^8`` (clipped): the env receives ``clip(theta + scale * a, low,
    high)`` (rad), ``theta`` the motor angles of the last observation (``scale`` rad per unit,
    > 0). ``a = 0`` holds the motors where they are. :meth:`delta` is the action that commands
    a given ``theta_des`` from an observation (for labelling, e.g. DAgger's expert)."""

    def __init__(self, env: gym.Env, scale: float) -> None:
        super().__init__(env)
        self.scale = float(check_number("motor_delta", scale, 1e-3, 1.0))
        self._low = env.action_space.low.astype(np.float64)
        self._high = env.action_space.high.astype(np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, env.action_space.shape, np.float32)
        self._theta = np.zeros(env.action_space.shape)

    def delta(self, obs: np.ndarray, theta_des: np.ndarray) -> np.ndarray:
        """The action (float32, clipped to [-1, 1]) that commands ``theta_des`` (rad) from ``obs``
        (its first entries the BertCrawl-v0 observation)."""
        a = (np.asarray(theta_des, np.float64) - np.asarray(obs, np.float64)[_MOTORS]) / self.scale
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._theta = np.asarray(obs[_MOTORS], np.float64)
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.clip(np.asarray(action, np.float64), -1.0, 1.0)
        target = np.clip(self._theta + self.scale * a, self._low, self._high)
        obs, reward, terminated, truncated, info = self.env.step(target)
        self._theta = np.asarray(obs[_MOTORS], np.float64)
        return obs, reward, terminated, truncated, info


def make_suite_env(
    terrain_suite: str | None = None,
    resample_terrain_seed: bool = True,
    max_difficulty: float = 1.0,
    history: int = 1,
    motor_delta: float | None = None,
    **base_kwargs: Any,
) -> gym.Env:
    """``BertCrawlEnv(**base_kwargs)``, with a :class:`SuiteTerrainWrapper` if ``terrain_suite``
    names a suite (then ``terrain`` and ``fixed_terrain`` must not be given), a
    :class:`MotorDeltaAction` of ``motor_delta`` rad per unit if given, and an
    :class:`ObservationHistory` of ``history`` observations if ``history`` > 1."""
    if terrain_suite is None:
        env: gym.Env = BertCrawlEnv(**base_kwargs)
    else:
        for clash in ("terrain", "fixed_terrain"):
            if clash in base_kwargs:
                raise ValueError(f"give either terrain_suite or {clash}, not both")
        # validate the suite name before building the MuJoCo model
        entries = terrains.suite(terrain_suite)
        env = BertCrawlEnv(terrain=entries[0], fixed_terrain=True, **base_kwargs)
        env = SuiteTerrainWrapper(env, entries, resample_terrain_seed, max_difficulty)
    if motor_delta is not None:
        env = MotorDeltaAction(env, motor_delta)
    return env if type(history) is int and history == 1 else ObservationHistory(env, history)
