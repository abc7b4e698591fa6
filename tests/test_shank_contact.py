"""Shank contacts: the env reports a thigh or shank touching the terrain, and a foot held up by
its shank on a block's edge is not counted as a lift-off (the leg still carries its load)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

import bert_gym  # noqa: F401
from bert_gym import observation
from policies.harness import run_episode, touching


def _tiles_env() -> gym.Env:
    env = gym.make("BertCrawl-v0", terrain={"kind": "tiles", "seed": 3, "max_height": 0.012})
    env.reset(seed=0)
    return env


def test_standing_on_flat_ground_no_shank_touches() -> None:
    env = gym.make("BertCrawl-v0")
    _, info = env.reset(seed=0)
    assert info["shank_contact"].shape == (4,) and not info["shank_contact"].any()
    _, _, _, _, info = env.step(env.unwrapped.last_action)
    assert info["contact"].all() and not info["shank_contact"].any()
    env.close()


def test_a_block_on_a_shank_is_a_shank_contact_of_that_leg_only() -> None:
    """A terrain box moved onto the rear left shank's middle: MuJoCo's contact list has the
    shank against the box, and the readings flag leg 2 (and no foot changes)."""
    env = _tiles_env()
    u = env.unwrapped
    m, d = u.model, u.data
    before = u._readings.contacts(m, d)
    boxes = [
        i
        for i in range(m.ngeom)
        if (m.geom(i).name or "").startswith("terrain_box") and m.geom_conaffinity[i] > 0
    ]  # the pool's boxes in use
    box = min(boxes, key=lambda i: float(np.prod(m.geom_size[i])))  # a tile, not the start pad
    assert np.all(m.geom_size[box] < 0.06)
    shank = m.geom("shank_Rl").id
    m.geom_pos[box] = d.geom_xpos[shank]
    u._boxes._rebuild_world_bvh()  # the world's bounding volumes, as after a terrain change
    mujoco.mj_forward(m, d)
    pairs = {tuple(sorted((int(c.geom1), int(c.geom2)))) for c in d.contact[: d.ncon]}
    assert tuple(sorted((box, shank))) in pairs  # the simulator sees it
    after = u._readings.contacts(m, d)
    np.testing.assert_array_equal(after.shank, [False, False, True, False])
    assert not before.shank.any()
    np.testing.assert_array_equal(after.in_contact, before.in_contact)
    env.close()


class _Scripted(gym.Env):
    """Infos of a scripted walk: leg 2's foot leaves at step 10 held up by its shank (SM 1.4
    cm), its shank leaves at step 30 (SM 3 cm), the leg is down again at step 50."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (observation.SIZE,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (8,), np.float32)
    dt = 0.02

    def _info(self) -> dict[str, Any]:
        k = self.k
        foot = np.ones(4, dtype=bool)
        shank = np.zeros(4, dtype=bool)
        if 10 <= k < 50:
            foot[2] = False
        if 10 <= k < 30:
            shank[2] = True
        return {
            "contact": foot,
            "shank_contact": shank,
            "stability_margin": 0.014 if k < 30 else 0.03,
            "trunk_position": np.zeros(3),
            "contact_forces": foot.astype(float),
            "distance": 0.0,
            "physics_warning": False,
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple:
        self.k = 0
        return np.zeros(observation.SIZE, np.float32), self._info()

    def step(self, action: np.ndarray) -> tuple:
        self.k += 1
        return np.zeros(observation.SIZE, np.float32), 0.0, False, self.k >= 60, self._info()


class _Still:
    def predict(self, obs: np.ndarray, **_: Any) -> tuple[np.ndarray, None]:
        return np.zeros(8), None


def test_a_foot_held_up_by_its_shank_lifts_off_when_the_shank_leaves() -> None:
    traj = run_episode(_Scripted(), _Still(), seed=0)
    assert [(lo["leg"], lo["margin"]) for lo in traj.liftoffs] == [(2, 0.03)]
    assert np.isclose(traj.liftoffs[0]["time"], 0.6)  # when the shank left, not the foot
    assert [(c["leg"], c["foot_down"]) for c in traj.shank_contacts] == [(2, False)]
    assert np.isclose(traj.shank_contacts[0]["time"], 0.2)


def test_touching_is_foot_or_shank() -> None:
    info = {"contact": np.array([1, 0, 0, 1], bool), "shank_contact": np.array([0, 1, 0, 0], bool)}
    np.testing.assert_array_equal(touching(info), [True, True, False, True])
