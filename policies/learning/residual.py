"""Residual RL on top of the thesis controller: the expert runs inside the environment.

    import gymnasium as gym
    import policies                                     # registers BertCrawlResidual-v0
    env = gym.make("BertCrawlResidual-v0", terrain="tiles", residual_scale=0.05)
    obs, info = env.reset(seed=0)
    obs, r, terminated, truncated, info = env.step(env.action_space.sample())

:class:`ResidualCrawlWrapper` takes a normalised residual ``r`` in ``[-1, 1]^8`` and commands

.. math::  \\theta^{des} = \\operatorname{clip}(\\theta^{expert} + s \\odot r,\\ low,\\ high)

with ``s`` = ``residual_scale`` (rad, scalar or one per joint) and ``low``/``high`` the base
env's action bounds. The expert (:class:`policies.CrawlPolicy`) sees exactly the observations
the base env returns and its controller is reset at every reset, so a zero residual reproduces
the expert's trajectory bit for bit.

With ``gait_residual=True`` the action gains three gait-level entries ``g`` (PMTG-style: the
policy modulates the gait generator rather than its joints): the expert's pace is scaled by
``2^g0`` (the speed it plans for, :func:`policies.crawl.pace.pace`), its margin target
(``sm_threshold``) by ``2^(0.2 g1)`` and its stride by ``2^(0.25 g2)``, through
:meth:`policies.crawl.gait.CrawlController.request_gait`. The controller takes them in Stance,
i.e. once per step (about every 2.4 s at the fastest pace): the latest value then counts.
``joint_residual=False`` leaves only the gait entries. ``gait_overlap=True`` adds a fourth,
``g3``: its positive part is the ``overlap`` request, which puts the overlapped phases (Unload
begun during Move CoG, Move CoG begun during Load; thesis Fig. 4.13 reordered,
:mod:`policies.crawl.overlap`) on their measured plateau at any pace
(:data:`policies.crawl.pace.OVERLAP_PLATEAU`), e.g. on uneven ground, where the expert's pace
has none. ``gait_height=True`` adds one more after it (``g3``, or ``g4`` with the overlap entry):
the ``height`` request, where in Alg. 3's band Move CoG puts the body (§4.4.4;
``GaitParams.height_fraction = 0.8 g``, 0 the middle of the band as the thesis, +-1 would be
its ends). The entries, in order: speed, margin, stride, [overlap], [height]. ``g = 0`` is the
expert, bit for bit.

The terrain per episode comes from :class:`bert_gym.wrappers.SuiteTerrainWrapper`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from bert_gym.env import BertCrawlEnv
from bert_gym.wrappers import make_suite_env
from policies.crawl.gait import CrawlController, Phase
from policies.crawl.pace import GAIT_REQUESTS, GaitRequest
from policies.crawl.policy import CrawlPolicy
from policies.harness import touching
from terrains.params import check_number

DEFAULT_RESIDUAL_SCALE = 0.05  # rad: a full residual (|r| = 1) moves a servo set-point by ~2.9°
# The options that add an optional gait entry (policies.crawl.pace.GAIT_REQUESTS), in order.
GAIT_OPTIONS: tuple[str, ...] = tuple(f"gait_{r.name}" for r in GAIT_REQUESTS if r.optional)
DEFAULT_MARGIN_THRESHOLD = 0.025  # m, true SM at a lift-off below which the margin term bites
DEFAULT_MARGIN_WEIGHT = 2.0  # reward per cm of true SM below the threshold at a lift-off
N_PHASES = len(Phase)  # size of the one-hot phase code in the observation


def gait_entries(**options: bool) -> tuple[GaitRequest, ...]:
    """The gait action's entries, in order: those of :data:`policies.crawl.pace.GAIT_REQUESTS`
    that are always there and the optional ones whose :data:`GAIT_OPTIONS` flag is True."""
    unknown = set(options) - set(GAIT_OPTIONS)
    if unknown:
        raise ValueError(f"gait options are {GAIT_OPTIONS}, got {sorted(unknown)}")
    return tuple(r for r in GAIT_REQUESTS if not r.optional or options.get(f"gait_{r.name}"))


class ResidualCrawlWrapper(gym.Wrapper):
    """BertCrawl-v0 with the thesis controller inside and a residual action on top.

    **Action**: ``Box(-1, 1, (8,), float32)``, normalised residual ``r`` (values outside are
    clipped to [-1, 1]); the base env receives ``clip(expert + residual_scale * r, low, high)``
    (rad). With ``gait_residual`` the gait entries follow (alone without ``joint_residual``):
    ``speed``, ``sm_threshold``, ``step_length``, then ``overlap`` (``gait_overlap``) and
    ``height`` (``gait_height``), in that order (module docstring, :meth:`gait_factors`).

    **Observation**: the base observation (38 floats), then optionally ``expert_action`` (8,
    rad, the expert's command for this state, clipped to the action bounds) and
    ``expert_phase`` (one-hot of :class:`policies.crawl.gait.Phase`, 9 floats).
    :attr:`observation_structure` maps the names to slices (the base names keep theirs).

    **Info**: the base env's info plus ``expert_action`` (rad, unclipped), ``applied_action``
    (rad, what was sent to the base env, after clipping; at reset the expert's first command)
    and ``expert_phase`` (int, the phase in which the expert computed the next action),
    ``expert_error`` (its error code, :class:`policies.crawl.gait.Error`), ``planned_margin``
    (m, the margin the expert planned for its current step; 0 before its first plan),
    ``planned_speed`` (m/s, the pace the expert planned for the speed command, flat-ground
    estimate, 0 while standing or before the first Stance), ``pace_clamped`` (the command is
    above what the pace allows here) and ``reward_margin``.

    **Reward**: the base env's terms (forward progress, alive, attitude, action rate) plus a
    stability-margin term: at a lift-off (a step in which one leg leaves the ground while the
    three others stay down; a leg touches it with its foot or its shank,
    :func:`policies.harness.touching`) whose true margin ``SM``
    (``info["stability_margin"]``, Def. 4.3) is below ``margin_threshold`` (m),
    ``-margin_weight * 100 * (margin_threshold - SM)``, i.e. ``margin_weight`` per cm short.
    Termination and truncation are the base env's.

    Arguments: ``residual_scale`` (rad, > 0, a number or 8 numbers), ``include_expert_action``,
    ``include_phase`` (bools), ``expert_params`` (dict of
    :class:`policies.crawl.policy.CrawlPolicy` keywords: :class:`policies.crawl.gait.GaitParams`
    overrides, and ``"robot"`` to tell the expert the robot, e.g. the env's own ``robot=``
    value; default the thesis' Bert), ``actuation`` (the base env's, so the expert compensates
    the right servo model), ``margin_threshold`` (m, in [0, 0.1]), ``margin_weight`` (>= 0),
    ``joint_residual``, ``gait_residual`` (bools), ``gait_overlap`` and ``gait_height`` (bools,
    each needs ``gait_residual``).
    """

    def __init__(
        self,
        env: gym.Env,
        residual_scale: float | Sequence[float] = DEFAULT_RESIDUAL_SCALE,
        include_expert_action: bool = True,
        include_phase: bool = True,
        expert_params: dict[str, Any] | None = None,
        actuation: str = "sea",
        margin_threshold: float = DEFAULT_MARGIN_THRESHOLD,
        margin_weight: float = DEFAULT_MARGIN_WEIGHT,
        joint_residual: bool = True,
        gait_residual: bool = False,
        gait_overlap: bool = False,
        gait_height: bool = False,
    ) -> None:
        super().__init__(env)
        self._margin_threshold = float(check_number("margin_threshold", margin_threshold, 0, 0.1))
        self._margin_weight = float(check_number("margin_weight", margin_weight, 0))
        base = env.unwrapped
        if not isinstance(base, BertCrawlEnv):
            raise ValueError("ResidualCrawlWrapper needs a BertCrawl-v0 environment inside")
        n = base.action_space.shape[0]
        self._scale = _checked_scale(residual_scale, n)
        options = {"gait_overlap": gait_overlap, "gait_height": gait_height}
        _check_flags(
            include_expert_action=include_expert_action,
            include_phase=include_phase,
            joint_residual=joint_residual,
            gait_residual=gait_residual,
            **options,
        )
        if expert_params is not None and not isinstance(expert_params, dict):
            raise ValueError(f"expert_params must be a dict, got {expert_params!r}")
        self._joint, self._gait = joint_residual, gait_residual
        self._gait_entries = gait_entries(**options) if gait_residual else ()
        self._low = base.action_space.low.astype(np.float64)
        self._high = base.action_space.high.astype(np.float64)
        params = dict(expert_params or {})
        params.setdefault("control_frequency", 1.0 / base.dt)
        self.expert = CrawlPolicy(actuation=actuation, **params)
        self._include_action = include_expert_action
        self._include_phase = include_phase
        size = (n if joint_residual else 0) + len(self._gait_entries)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(size,), dtype=np.float32)
        self.observation_structure, self.observation_space = self._observation_layout(base)
        self._state: Any = None
        self._expert_action = np.zeros(n, dtype=np.float32)
        self._phase = int(Phase.INIT)
        self._error = 0
        self._contact = np.ones(4, dtype=bool)

    def _observation_layout(self, base: BertCrawlEnv) -> tuple[dict[str, slice], spaces.Box]:
        """The observation's structure (name -> slice) and space: the base env's, then the
        expert's action and phase if they are included."""
        structure = dict(base.observation_structure)
        size = base.observation_space.shape[0]
        lows = [base.observation_space.low]
        highs = [base.observation_space.high]
        if self._include_action:
            n = base.action_space.shape[0]
            structure["expert_action"] = slice(size, size + n)
            size += n
            lows.append(base.action_space.low)
            highs.append(base.action_space.high)
        if self._include_phase:
            structure["expert_phase"] = slice(size, size + N_PHASES)
            size += N_PHASES
            lows.append(np.zeros(N_PHASES, dtype=np.float32))
            highs.append(np.ones(N_PHASES, dtype=np.float32))
        space = spaces.Box(
            np.concatenate(lows).astype(np.float32),
            np.concatenate(highs).astype(np.float32),
            dtype=np.float32,
        )
        return structure, space

    @property
    def expert_controller(self) -> CrawlController:
        """The expert's controller inside the env (its ``params`` and ``telemetry``)."""
        return self._state[0]

    @property
    def residual_scale(self) -> np.ndarray:
        """Per-joint residual scale, rad per unit of normalised residual."""
        return self._scale.copy()

    def _consult_expert(self, obs: np.ndarray, start: bool = False) -> None:
        action, self._state = self.expert.predict(
            obs, state=self._state, episode_start=np.array([start]), deterministic=True
        )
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
        planned = float(self.expert.telemetry[0].planned_sm)
        info["planned_margin"] = planned if math.isfinite(planned) else 0.0
        telemetry = self.expert.telemetry[0]
        speed = float(telemetry.planned_speed)
        info["planned_speed"] = speed if math.isfinite(speed) else 0.0
        info["pace_clamped"] = bool(telemetry.pace_clamped)
        return info

    def _margin_term(self, info: dict[str, Any]) -> float:
        """The stability-margin reward of this step (<= 0), see the class docstring."""
        contact = touching(info)
        liftoff = contact.sum() == 3 and (self._contact & ~contact).sum() == 1
        self._contact = contact
        short = self._margin_threshold - float(info["stability_margin"])
        if not liftoff or short <= 0:
            return 0.0
        return -self._margin_weight * 100.0 * short

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._state = None  # the expert's controller starts over: Init on this observation
        self._consult_expert(obs, start=True)
        self._contact = touching(info)
        expert = self._expert_action.astype(np.float64)
        applied = np.clip(expert, self._low, self._high)
        info = self._info(info, applied, expert)
        info["reward_margin"] = 0.0
        return self._observation(obs), info

    def applied_action(self, residual: np.ndarray) -> np.ndarray:
        """The motor command (rad, float64) that ``residual`` gives in the current state."""
        dtype = np.asarray(residual).dtype
        if dtype.kind not in "fiu":  # as the base env: bools, complex numbers are not cast
            raise ValueError(f"residual must be real numbers, got dtype {dtype}")
        r = np.asarray(residual, dtype=np.float64)
        if r.shape != self.action_space.shape:
            raise ValueError(f"residual must have shape {self.action_space.shape}, got {r.shape}")
        if not np.all(np.isfinite(r)):
            raise ValueError(f"residual must be finite (no NaN or inf), got {r.tolist()}")
        r = np.clip(r, -1.0, 1.0)
        expert = self._expert_action.astype(np.float64)
        if not self._joint:
            return np.clip(expert, self._low, self._high)
        return np.clip(expert + self._scale * r[: len(self._scale)], self._low, self._high)

    def gait_factors(self, residual: np.ndarray) -> dict[str, float]:
        """The :meth:`policies.crawl.gait.CrawlController.request_gait` factors of
        ``residual``'s gait entries (empty without ``gait_residual``), each by its row of
        :data:`policies.crawl.pace.GAIT_REQUESTS`: ``2^(exponent g)`` for a factor, ``g``
        clipped to the range of a fraction (``overlap`` ``max(g, 0)``, ``height`` ``g``)."""
        if not self._gait:
            return {}
        g = np.clip(np.asarray(residual, dtype=np.float64)[-len(self._gait_entries) :], -1, 1)
        entries = self._gait_entries
        return {entry.name: entry.of_action(value) for entry, value in zip(entries, g, strict=True)}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        expert = self._expert_action.astype(np.float64)
        applied = self.applied_action(action)
        if self._gait:
            for controller in self._state:
                controller.request_gait(**self.gait_factors(action))
        obs, reward, terminated, truncated, info = self.env.step(applied)
        self._consult_expert(obs)
        info = self._info(info, applied, expert)
        info["reward_margin"] = margin = self._margin_term(info)
        return self._observation(obs), float(reward) + margin, terminated, truncated, info


RATE_TICKS = 100  # GaitStepWrapper's reward: base reward per this many ticks (2 s at 50 Hz)


class GaitStepWrapper(gym.Wrapper):
    """One action per gait step: the gait-only residual env, stepped until the expert has
    finished a step (``telemetry.step_count`` grew), fell, stopped with an error (which ends
    the episode: ``terminated``, and costs ``stop_penalty``) or the episode ended; at most
    ``max_ticks`` control steps (a standing robot takes no steps).

    For training a gait-level residual (a semi-MDP: the controller reads the gait action only
    in Stance, once per step, so per-tick decisions would leave PPO to find which one counted).
    The reward is a rate: ``RATE_TICKS`` times the mean over the ticks of the base env's
    reward terms, plus the sum of the margin terms (``info["reward_margin"]``). A sum would pay
    a step by its stride whatever its duration, so a faster pace would earn nothing per
    decision; the rate pays speed. The observation and info are those of the last tick (with
    ``ticks``, how many ran, and ``reward_sum``, the plain sum). Evaluate the trained policy in
    the tick-rate env it wraps (``BertCrawlResidual-v0`` with ``gait_residual=True,
    joint_residual=False``): there the policy is asked every tick, and the controller takes the
    action of the last Stance tick.
    """

    def __init__(
        self, env: ResidualCrawlWrapper, max_ticks: int = 500, stop_penalty: float = 0.0
    ) -> None:
        super().__init__(env)
        if not (env._gait and not env._joint):
            raise ValueError("GaitStepWrapper needs gait_residual=True and joint_residual=False")
        self._max_ticks = int(check_number("max_ticks", max_ticks, 1))
        self._stop_penalty = float(check_number("stop_penalty", stop_penalty, 0))

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        inner: ResidualCrawlWrapper = self.env  # type: ignore[assignment]
        start = inner.expert_controller.telemetry.step_count
        total, margin, ticks = 0.0, 0.0, 0
        while True:
            obs, reward, terminated, truncated, info = inner.step(action)
            total += reward
            margin += info["reward_margin"]
            ticks += 1
            stopped = info["expert_error"] != 0
            terminated = terminated or stopped  # a controller stop ends the walk (a failure)
            stepped = inner.expert_controller.telemetry.step_count > start
            if terminated or truncated or stepped or ticks >= self._max_ticks:
                break
        info["ticks"], info["reward_sum"] = ticks, total
        rate = (
            RATE_TICKS * (total - margin) / ticks + margin - (self._stop_penalty if stopped else 0)
        )
        return obs, rate, terminated, truncated, info


def _checked_scale(residual_scale: float | Sequence[float], n: int) -> np.ndarray:
    """``residual_scale`` (rad, a number or ``n``) as ``n`` positive numbers."""
    scale = np.asarray(residual_scale, dtype=np.float64)
    if scale.shape not in ((), (n,)) or not np.all(np.isfinite(scale)) or np.any(scale <= 0):
        raise ValueError(
            f"residual_scale must be a positive number or {n} positive numbers (rad), "
            f"got {residual_scale!r}"
        )
    return np.broadcast_to(scale, (n,)).copy()


def _check_flags(**flags: bool) -> None:
    """The wrapper's bool options: bools, a residual at all, the optional gait entries only
    with the gait residual."""
    for name, flag in flags.items():
        if not isinstance(flag, bool):
            raise ValueError(f"{name} must be a bool, got {flag!r}")
    if not (flags["joint_residual"] or flags["gait_residual"]):
        raise ValueError("joint_residual and gait_residual cannot both be False")
    for name in GAIT_OPTIONS:
        if flags[name] and not flags["gait_residual"]:
            raise ValueError(f"{name} needs gait_residual=True")


def make_residual_env(
    residual_scale: float | Sequence[float] = DEFAULT_RESIDUAL_SCALE,
    include_expert_action: bool = True,
    include_phase: bool = True,
    expert_params: dict[str, Any] | None = None,
    margin_threshold: float = DEFAULT_MARGIN_THRESHOLD,
    margin_weight: float = DEFAULT_MARGIN_WEIGHT,
    joint_residual: bool = True,
    gait_residual: bool = False,
    gait_overlap: bool = False,
    gait_height: bool = False,
    per_gait_step: bool = False,
    stop_penalty: float = 0.0,
    **kwargs: Any,
) -> gym.Env:
    """Entry point of ``BertCrawlResidual-v0``: BertCrawl-v0 built from the remaining kwargs
    (plain JSON values, see :class:`bert_gym.env.BertCrawlEnv`; plus ``terrain_suite``,
    ``resample_terrain_seed`` and ``max_difficulty`` of :func:`make_suite_env`), wrapped in a
    :class:`ResidualCrawlWrapper` with ``residual_scale`` (rad), ``include_expert_action``,
    ``include_phase``, ``expert_params``, ``margin_threshold`` (m), ``margin_weight``,
    ``joint_residual``, ``gait_residual``, ``gait_overlap`` and ``gait_height``; with
    ``per_gait_step`` (gait-only) in a :class:`GaitStepWrapper`, one action per gait step (a
    controller stop costing ``stop_penalty``)."""
    if any(isinstance(s, bool) for s in np.ravel(np.asarray(residual_scale, dtype=object))):
        raise ValueError(f"residual_scale must be numbers (rad), not bools, got {residual_scale!r}")
    if isinstance(residual_scale, list | tuple):
        residual_scale = [float(s) for s in residual_scale]
    elif not isinstance(residual_scale, int | float) or not math.isfinite(residual_scale):
        raise ValueError(
            f"residual_scale must be a number or a list of 8 numbers, got {residual_scale!r}"
        )
    env = ResidualCrawlWrapper(
        make_suite_env(**kwargs),
        residual_scale=residual_scale,
        include_expert_action=include_expert_action,
        include_phase=include_phase,
        expert_params=expert_params,
        actuation=kwargs.get("actuation", "sea"),
        margin_threshold=margin_threshold,
        margin_weight=margin_weight,
        joint_residual=joint_residual,
        gait_residual=gait_residual,
        gait_overlap=gait_overlap,
        gait_height=gait_height,
    )
    return GaitStepWrapper(env, stop_penalty=stop_penalty) if per_gait_step else env
