"""The expert's walks, bit for bit: SHA-256 of every action and telemetry value it produced
(floats at float32 precision, the actions' own, so that the CPU's SIMD does not count).

A refactor of the controller (:mod:`policies.crawl`), the harness or the residual env must
leave these walks exactly as they were: ``tests/data/walk_hashes.json`` holds the hashes
recorded at the commit before the refactor of issue 20, item 3 (``residual_tiles`` re-recorded
when Step's contact became relative to the leg's in-air reading: its fast swing reads a
positive f_z in the air). Each case walks a few thousand control steps on a course of
``terrains.suite("thesis")`` (flat, Sim. 5's tiles,
Exp. 1's 10.4 mm step; Sim. 4's blocks, where a foot is re-placed), with the overlapped
phases, without the speed command, with a balancing transition, into error 1 (the hard
stairs) and error 2 (contact never detected: swing retries), and in the residual env with
gait requests; the harness's trajectory of a walk is hashed too. The hashes of the values
rounded to float32 were recorded at ``f83fa6b`` on an AVX2 machine, whose float32 actions were
those recorded at the commit before the refactor on an AVX-512 one. Re-record (only when a
change of behaviour is meant) with ``python tests/test_walk_regression.py``.
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
import policies  # noqa: F401  (registers BertCrawlResidual-v0)
import terrains
from policies import CrawlPolicy
from policies.harness import run_episode

HASHES = Path(__file__).parent / "data" / "walk_hashes.json"
STEPS = 3000  # control steps per walk (60 s at 50 Hz)
_COURSES = {spec["name"]: spec for spec in terrains.suite("thesis")}
FLAT, TILES, STEP = (
    _COURSES["thesis_sim3_flat"],
    _COURSES["thesis_sim5_rough"],
    _COURSES["thesis_exp1_step"],
)
_HARD = {spec["name"]: spec for spec in terrains.suite("hard")}
_COUNTERS = ("swing_retries", "fallback_plans", "foot_replacements")  # renamed, same values


def _telemetry_row(tel: Any) -> list[float]:
    """Every telemetry value of one tick as floats (the counters by position)."""
    counters = [getattr(tel, name) for name in _COUNTERS]
    scalars = [
        tel.phase,
        tel.selected_leg,
        tel.a_des,
        tel.planned_sm,
        tel.z_max,
        tel.z_min,
        tel.error,
        tel.step_count,
        *counters,
        tel.contact_force,
        tel.command,
        tel.planned_speed,
        tel.pace_clamped,
        tel.rough,
        tel.unloading,
    ]
    return [float(v) for v in scalars] + list(tel.pose_des) + list(tel.task_des)


def _f32(a: Any) -> np.ndarray:
    """``a`` as hashed: floats rounded to float32, the precision of the env's actions. The
    float64 last bits depend on the CPU: numpy's sin, cos and exp take other SIMD paths on
    AVX-512 than on AVX2 and differ there by an ulp (seen: the same walks, identical float32
    actions, other float64 telemetry on an AVX2 machine than on the one that recorded them)."""
    a = np.asarray(a)
    return a.astype(np.float32) if a.dtype.kind == "f" else a


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(_f32(a)).tobytes())
    return h.hexdigest()


def _rounded(value: Any) -> Any:
    """Every float of a JSON-like ``value`` rounded to float32 (:func:`_f32`)."""
    if isinstance(value, float):
        return float(np.float32(value))
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_rounded(v) for v in value]
    return value


def _expert_walk(
    spec: dict[str, Any],
    steps: int = STEPS,
    balance: Callable[[Any], None] | None = None,
    **params: Any,
) -> dict[str, str]:
    env = gym.make("BertCrawl-v0", terrain=spec, time_limit=steps / 50.0 + 1.0)
    policy = CrawlPolicy(**params)
    obs, _ = env.reset(seed=0)
    actions, rows, state = [], [], None
    for k in range(steps):
        if balance is not None and k == 100:
            balance(state[0])
        action, state = policy.predict(obs, state, episode_start=np.array([k == 0]))
        actions.append(action)
        rows.append(_telemetry_row(policy.telemetry[0]))
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    env.close()
    return {"actions": _digest(np.array(actions)), "telemetry": _digest(np.array(rows))}


def _residual_walk(spec: dict[str, Any], steps: int = STEPS) -> dict[str, str]:
    """The gait-only residual env with the overlap and height entries, a fixed action."""
    env = gym.make(
        "BertCrawlResidual-v0",
        terrain=spec,
        time_limit=steps / 50.0 + 1.0,
        gait_residual=True,
        joint_residual=False,
        gait_overlap=True,
        gait_height=True,
    )
    obs, info = env.reset(seed=0)
    action = np.array([0.3, -0.4, 0.5, 0.6, 0.25], dtype=np.float32)
    observations, applied, rewards = [obs], [info["applied_action"]], []
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        applied.append(info["applied_action"])
        rewards.append([reward, info["reward_margin"], info["planned_margin"]])
        if terminated or truncated:
            break
    env.close()
    return {
        "observations": _digest(np.array(observations)),
        "applied": _digest(np.array(applied)),
        "rewards": _digest(np.array(rewards)),
    }


def _harness_walk(spec: dict[str, Any], steps: int = STEPS) -> dict[str, str]:
    env = gym.make("BertCrawl-v0", terrain=spec, time_limit=steps / 50.0 + 1.0)
    out = run_episode(env, CrawlPolicy(unload_overlap=0.8, load_overlap=0.5), seed=0)
    env.close()
    events = json.dumps(
        _rounded([out.liftoffs, out.unplanned_contact_losses, out.shank_contacts]),
        sort_keys=True,
    )
    arrays = (
        out.time,
        out.phase,
        out.task,
        out.pose_des,
        out.task_des,
        out.trunk_position,
        out.joint_angles,
        out.motor_angles,
        out.contact_forces,
    )
    scalars = [out.distance, out.terminated, out.truncated, out.error, out.steps, out.reward]
    return {"arrays": _digest(*arrays), "events": events, "scalars": json.dumps(_rounded(scalars))}


def _lean(controller: Any) -> None:
    controller.balance((0.01, -0.005, 0.02, 0.0), leg=0, a=-1.0, duration=1.0)


CASES: dict[str, Callable[[], dict[str, str]]] = {
    "flat": lambda: _expert_walk(FLAT),
    "tiles": lambda: _expert_walk(TILES),
    "step": lambda: _expert_walk(STEP, steps=2 * STEPS),
    "tiles_overlap": lambda: _expert_walk(TILES, unload_overlap=0.8, load_overlap=0.5),
    "step_thesis_gait": lambda: _expert_walk(STEP, follow_command=False),
    "uneven_replaces": lambda: _expert_walk(_COURSES["thesis_sim4_uneven"]),
    # the thesis' stop (error code 1) with the re-plan of issue 25 off, and the re-plan's walk
    "stairs_error_1": lambda: _expert_walk(
        _HARD["hard_stairs_d100"], steps=3400, replan_shifts=(), replan_pitches=()
    ),
    "stairs_replan": lambda: _expert_walk(_HARD["hard_stairs_d100"], steps=3400),
    "flat_no_ground": lambda: _expert_walk(
        FLAT, steps=800, contact_threshold=20.0, edge_threshold=20.0
    ),
    "flat_balance": lambda: _expert_walk(
        {"kind": "flat"}, steps=400, balance=_lean, follow_command=False
    ),
    "residual_tiles": lambda: _residual_walk(TILES),
    "harness_step": lambda: _harness_walk(STEP),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_walks_are_those_recorded(case: str) -> None:
    expected = json.loads(HASHES.read_text())[case]
    assert CASES[case]() == expected


if __name__ == "__main__":
    names = sys.argv[1:] or list(CASES)
    recorded = json.loads(HASHES.read_text()) if HASHES.exists() else {}
    for name in names:
        recorded[name] = CASES[name]()
        print(name, recorded[name], flush=True)
    HASHES.parent.mkdir(exist_ok=True)
    HASHES.write_text(json.dumps(recorded, indent=1, sort_keys=True) + "\n")
