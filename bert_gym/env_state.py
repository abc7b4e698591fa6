"""Pickling ``BertCrawl-v0``: the state of an env that ``pickle`` and vector envs carry over.

The constructor's arguments rebuild the env; then the RNG, the terrain, the robot in force
(drawn by ``randomize=``, with the commands in flight and the push schedule) and MuJoCo's
integration state are restored, so that the copy continues bit for bit.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

if TYPE_CHECKING:
    from bert_gym.env import BertCrawlEnv


def snapshot(env: BertCrawlEnv) -> dict[str, Any]:
    """What :func:`restore` needs to continue ``env`` (``env.__getstate__``)."""
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(env.model, spec))
    mujoco.mj_getState(env.model, env.data, state, spec)
    return {
        "kwargs": env._kwargs,
        "physics": state,
        "heightmap": env._heightmap,
        "terrain_used": env._terrain_used,
        "rng": None if env._np_random is None else env._np_random.bit_generator.state,
        "prev_action": env._prev_action,
        "last_obs": env._last_obs,
        "x0": env._x0,
        "x_prev": env._x_prev,
        "crossed": env._crossed,
        "spec": env._spec,
        "warnings": env._warning_counts,
        "last_info": env._last_info,
        "variations": env._variations.state(),
    }


def restore(env: BertCrawlEnv, state: dict[str, Any]) -> None:
    """Make ``env`` (unpickled, not initialised) the one ``state`` was taken of."""
    env.__init__(**state["kwargs"])
    if state["rng"] is not None:
        env._np_random = np.random.Generator(np.random.PCG64())
        env._np_random.bit_generator.state = state["rng"]
        if env._variations.noise is not None:  # the sensors draw from it
            env._variations.noise.rng = env._np_random
    if "variations" in state:  # the robot in force into the model, before terrain and state
        env._variations.set_state(state["variations"], env.data, env._actuation)
    if state["heightmap"] is not None:
        env.set_heightfield(state["heightmap"], state["terrain_used"])
    mujoco.mj_setState(env.model, env.data, state["physics"], mujoco.mjtState.mjSTATE_INTEGRATION)
    mujoco.mj_forward(env.model, env.data)
    env._prev_action = state["prev_action"]
    env._last_obs = state["last_obs"]
    env._x0 = state["x0"]
    env._x_prev = state["x_prev"]
    env._crossed = state.get("crossed", False)
    env._spec = state.get("spec")
    counts = state["warnings"]
    env._warning_counts = None if counts is None else np.asarray(counts).tolist()
    env._last_info = state.get("last_info", {})
    env._physics_step.forwarded()  # mj_forward above
