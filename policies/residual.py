"""Residual RL on top of the thesis controller: the expert runs inside the environment.

    import gymnasium as gym
    import bert_gym                                     # registers BertCrawlResidual-v0
    env = gym.make("BertCrawlResidual-v0", terrain="tiles", residual_scale=0.05)
    obs, info = env.reset(seed=0)
    obs, r, terminated, truncated, info = env.step(env.action_space.sample())

:class:`ResidualCrawlWrapper` takes a normalised residual ``r`` in ``[-1, 1]^8`` and commands

.. math::  \\theta^{des} = \\operatorname{clip}(\\theta^{expert} + s \\odot r,\\ low,\\ high)

with ``s`` = ``residual_scale`` (rad, scalar or one per joint) and ``low``/``high`` the base
env's action bounds. The expert (:class:`policies.CrawlPolicy`) sees exactly the observations
the base env returns and its controller is reset at every reset, so a zero residual reproduces
the expert's trajectory bit for bit.

:class:`SuiteTerrainWrapper` draws a terrain from a :func:`terrains.suite` per episode, from the
episode's RNG: it writes the height map through the base env's public
:meth:`~bert_gym.env.BertCrawlEnv.set_heightfield` *before* the base reset, with the base env
built with ``fixed_terrain=True`` so that its reset keeps that map. The initial state and the
reset ``info`` are therefore computed on the chosen terrain.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import terrains
from bert_gym.env import BertCrawlEnv
from policies.gait import Phase
from policies.policy import CrawlPolicy

DEFAULT_RESIDUAL_SCALE = 0.05  # rad: a full residual (|r| = 1) moves a servo set-point by ~2.9°
N_PHASES = len(Phase)  # size of the one-hot phase code in the observation


def _difficulty(entry: dict[str, Any]) -> float:
    """Difficulty of a suite entry in [0, 1]; entries without one (flat ground) count as 0."""
    return float(entry.get("difficulty", 0.0))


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
        if not isinstance(max_difficulty, int | float) or not 0.0 <= max_difficulty <= 1.0:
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
        elif isinstance(index, int | np.integer) and 0 <= index < len(self._entries):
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


class ResidualCrawlWrapper(gym.Wrapper):
    """BertCrawl-v0 with the thesis controller inside and a residual action on top.

    **Action**: ``Box(-1, 1, (8,), float32)``, normalised residual ``r`` (values outside are
    clipped to [-1, 1]); the base env receives ``clip(expert + residual_scale * r, low, high)``
    (rad).

    **Observation**: the base observation (38 floats), then optionally ``expert_action`` (8,
    rad, the expert's command for this state, clipped to the action bounds) and
    ``expert_phase`` (one-hot of :class:`policies.gait.Phase`, 9 floats).
    :attr:`observation_structure` maps the names to slices (the base names keep theirs).

    **Info**: the base env's info plus ``expert_action`` (rad, unclipped), ``applied_action``
    (rad, what was sent to the base env, after clipping; at reset the expert's first command)
    and ``expert_phase`` (int, the phase in which the expert computed the next action) and
    ``expert_error`` (its error code, :class:`policies.gait.Error`).
    Reward, termination and truncation are the base env's.

    Arguments: ``residual_scale`` (rad, > 0, a number or 8 numbers), ``include_expert_action``,
    ``include_phase`` (bools), ``expert_params`` (dict of :class:`policies.gait.GaitParams`
    overrides), ``actuation`` (the base env's, so the expert compensates the right servo model).
    """

    def __init__(
        self,
        env: gym.Env,
        residual_scale: float | Sequence[float] = DEFAULT_RESIDUAL_SCALE,
        include_expert_action: bool = True,
        include_phase: bool = True,
        expert_params: dict[str, Any] | None = None,
        actuation: str = "sea",
    ) -> None:
        super().__init__(env)
        base = env.unwrapped
        if not isinstance(base, BertCrawlEnv):
            raise ValueError("ResidualCrawlWrapper needs a BertCrawl-v0 environment inside")
        scale = np.asarray(residual_scale, dtype=np.float64)
        n = base.action_space.shape[0]
        if scale.shape not in ((), (n,)) or not np.all(np.isfinite(scale)) or np.any(scale <= 0):
            raise ValueError(
                f"residual_scale must be a positive number or {n} positive numbers (rad), "
                f"got {residual_scale!r}"
            )
        for name, flag in (
            ("include_expert_action", include_expert_action),
            ("include_phase", include_phase),
        ):
            if not isinstance(flag, bool):
                raise ValueError(f"{name} must be a bool, got {flag!r}")
        if expert_params is not None and not isinstance(expert_params, dict):
            raise ValueError(f"expert_params must be a dict, got {expert_params!r}")
        self._scale = np.broadcast_to(scale, (n,)).copy()
        self._low = base.action_space.low.astype(np.float64)
        self._high = base.action_space.high.astype(np.float64)
        params = dict(expert_params or {})
        params.setdefault("control_frequency", 1.0 / base.dt)
        self.expert = CrawlPolicy(actuation=actuation, **params)
        self._include_action = include_expert_action
        self._include_phase = include_phase

        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        structure = dict(base.observation_structure)
        size = base.observation_space.shape[0]
        lows = [base.observation_space.low]
        highs = [base.observation_space.high]
        if include_expert_action:
            structure["expert_action"] = slice(size, size + n)
            size += n
            lows.append(base.action_space.low)
            highs.append(base.action_space.high)
        if include_phase:
            structure["expert_phase"] = slice(size, size + N_PHASES)
            size += N_PHASES
            lows.append(np.zeros(N_PHASES, dtype=np.float32))
            highs.append(np.ones(N_PHASES, dtype=np.float32))
        self.observation_structure: dict[str, slice] = structure
        self.observation_space = spaces.Box(
            np.concatenate(lows).astype(np.float32),
            np.concatenate(highs).astype(np.float32),
            dtype=np.float32,
        )
        self._state: Any = None
        self._expert_action = np.zeros(n, dtype=np.float32)
        self._phase = int(Phase.INIT)
        self._error = 0

    @property
    def residual_scale(self) -> np.ndarray:
        """Per-joint residual scale, rad per unit of normalised residual."""
        return self._scale.copy()

    def _consult_expert(self, obs: np.ndarray) -> None:
        action, self._state = self.expert.predict(obs, state=self._state, deterministic=True)
        self._expert_action = np.asarray(action, dtype=np.float32)
        self._phase = int(self.expert.telemetry[0].phase)
        self._error = int(self.expert.telemetry[0].error)

    def _observation(self, obs: np.ndarray) -> np.ndarray:
        parts = [obs]
        if self._include_action:
            parts.append(np.clip(self._expert_action, self._low, self._high).astype(np.float32))
        if self._include_phase:
            parts.append(np.eye(N_PHASES, dtype=np.float32)[self._phase])
        return np.concatenate(parts).astype(np.float32)

    def _info(self, info: dict[str, Any], applied: np.ndarray, expert: np.ndarray) -> dict:
        info = dict(info)
        info["expert_action"] = expert.copy()
        info["applied_action"] = applied.copy()
        info["expert_phase"] = self._phase
        info["expert_error"] = self._error  # the inner controller's error code (0: none)
        return info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._state = None  # fresh controller: it runs Init on this first observation
        self._consult_expert(obs)
        expert = self._expert_action.astype(np.float64)
        applied = np.clip(expert, self._low, self._high)
        return self._observation(obs), self._info(info, applied, expert)

    def applied_action(self, residual: np.ndarray) -> np.ndarray:
        """The motor command (rad, float64) that ``residual`` gives in the current state."""
        r = np.asarray(residual, dtype=np.float64)
        if r.shape != self.action_space.shape:
            raise ValueError(f"residual must have shape {self.action_space.shape}, got {r.shape}")
        if not np.all(np.isfinite(r)):
            raise ValueError(f"residual must be finite (no NaN or inf), got {r.tolist()}")
        r = np.clip(r, -1.0, 1.0)
        return np.clip(
            self._expert_action.astype(np.float64) + self._scale * r, self._low, self._high
        )

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        expert = self._expert_action.astype(np.float64)
        applied = self.applied_action(action)
        obs, reward, terminated, truncated, info = self.env.step(applied)
        self._consult_expert(obs)
        return (
            self._observation(obs),
            reward,
            terminated,
            truncated,
            self._info(info, applied, expert),
        )


WRAPPER_KWARGS = ("residual_scale", "include_expert_action", "include_phase", "expert_params")
SUITE_KWARGS = ("terrain_suite", "resample_terrain_seed", "max_difficulty")


def make_suite_env(
    terrain_suite: str | None = None,
    resample_terrain_seed: bool = True,
    max_difficulty: float = 1.0,
    **base_kwargs: Any,
) -> gym.Env:
    """``BertCrawlEnv(**base_kwargs)``, with a :class:`SuiteTerrainWrapper` if ``terrain_suite``
    names a suite (then ``terrain`` and ``fixed_terrain`` must not be given)."""
    if terrain_suite is None:
        return BertCrawlEnv(**base_kwargs)
    for clash in ("terrain", "fixed_terrain"):
        if clash in base_kwargs:
            raise ValueError(f"give either terrain_suite or {clash}, not both")
    # validate the suite name before building the MuJoCo model
    entries = terrains.suite(terrain_suite)
    env = BertCrawlEnv(terrain=entries[0], fixed_terrain=True, **base_kwargs)
    return SuiteTerrainWrapper(env, entries, resample_terrain_seed, max_difficulty)


def make_residual_env(
    residual_scale: float | Sequence[float] = DEFAULT_RESIDUAL_SCALE,
    include_expert_action: bool = True,
    include_phase: bool = True,
    expert_params: dict[str, Any] | None = None,
    **kwargs: Any,
) -> ResidualCrawlWrapper:
    """Entry point of ``BertCrawlResidual-v0``: BertCrawl-v0 built from the remaining kwargs
    (plain JSON values, see :class:`bert_gym.env.BertCrawlEnv`; plus ``terrain_suite``,
    ``resample_terrain_seed`` and ``max_difficulty`` of :func:`make_suite_env`), wrapped in a
    :class:`ResidualCrawlWrapper` with ``residual_scale`` (rad), ``include_expert_action``,
    ``include_phase`` and ``expert_params``."""
    if isinstance(residual_scale, list | tuple):
        residual_scale = [float(s) for s in residual_scale]
    elif not isinstance(residual_scale, int | float) or not math.isfinite(residual_scale):
        raise ValueError(
            f"residual_scale must be a number or a list of 8 numbers, got {residual_scale!r}"
        )
    return ResidualCrawlWrapper(
        make_suite_env(**kwargs),
        residual_scale=residual_scale,
        include_expert_action=include_expert_action,
        include_phase=include_phase,
        expert_params=expert_params,
        actuation=kwargs.get("actuation", "sea"),
    )
