"""Sequence policies: a GRU over the observation stream, so that the learner can hold the gait's
state (the phase, its timers, the selected leg) that the expert keeps and the observation lacks.

    from policies.sequence import SequencePolicy
    policy = SequencePolicy.load("runs/phase/model.zip")
    action, state = policy.predict(obs, state=None, episode_start=np.array([True]))
    action, state = policy.predict(obs, state=state, episode_start=np.array([False]))

Two learners share the network (:class:`SequenceNet`):

* ``"gru"``, recurrent behavioural cloning: observation (38, normalised) -> GRU -> action head.
* ``"phase"``, the phase student: the GRU's state also predicts the expert's phase (the 9
  :class:`policies.crawl.fsm.Phase` codes) and selected leg (FR, FL, RL, RR), trained on the
  expert's telemetry as auxiliary targets, and the action head reads its own prediction (the
  softmax of each, through a learnt embedding) besides the GRU's state. Nothing of the expert
  runs when it acts.

The action head predicts the motor angles to command, normalised by the demonstrations' mean
and spread (``target="absolute"``, the default), or their change from the motor angles the
observation reports (``target="motor"``, normalised likewise); either way the policy commands
absolute motor angles, as ``BertCrawl-v0`` takes them, clipped to the action bounds. The change
fits the expert's actions more closely, but in closed loop it integrates every error of the
network into the motor angles (measured: the learner falls within 2 s), so it is not the
default.

**Action chunking** (``horizon`` > 1, either learner): the action head predicts the commands of
the next ``horizon`` steps at once (each relative to the reference of the step it is predicted
at), and the policy executes them with ACT's temporal ensembling (Zhao et al. 2023, "Learning
Fine-Grained Bimanual Manipulation with Low-Cost Hardware", arXiv 2304.13705): the command of
step t is the weighted mean of every chunk's prediction for t, weight ``exp(-m i)`` with i = 0
the oldest prediction (``m`` = ``ensemble_decay``, per step; ACT's 0.01). The pending
predictions are carried in the policy's state after the GRU's, so stepping stays stateless for
the caller. ``horizon`` 1 is the plain learner, bit for bit.

:meth:`SequencePolicy.predict` has stable-baselines3's recurrent signature (``state`` the GRU's
hidden state and any pending chunks, shape ``(1, n_envs, state_size)``, reset to zeros where
``episode_start`` is true), so :func:`policies.harness.run_episode` and ``bert-crawl evaluate
--policy`` carry the state across steps. A saved policy is one ``.zip`` (``config.json`` +
``weights.pt``) with the sidecar ``{"algo": "sequence", "env_id": "BertCrawl-v0", ...}``
(:mod:`policies.saved`). Training: :mod:`policies.learning.sequence`.
"""

from __future__ import annotations

import dataclasses
import io
import json
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from bert_gym import observation
from bert_gym.robot import N_JOINTS, N_LEGS
from policies.crawl.fsm import Phase

SEQUENCE_ALGO = "sequence"  # the sidecar's "algo" of a saved SequencePolicy
LEARNERS = ("gru", "phase")  # recurrent BC; the phase student
TARGETS = ("absolute", "motor")  # the action head's output: motor angles, or their change
N_PHASES = len(Phase)  # classes of the phase head (Phase codes 0-8)
FORMAT = 1  # version of the saved zip's layout
MOTORS = observation.STRUCTURE["motor_angles"]  # slice of the observation, rad


@dataclasses.dataclass(frozen=True)
class SequenceConfig:
    """Shape of a :class:`SequenceNet`: ``learner`` one of :data:`LEARNERS`, ``hidden`` GRU
    units, ``head`` units of the action head's hidden layer, ``phase_embedding`` and
    ``leg_embedding`` sizes of the embeddings the phase student's action head reads, ``target``
    one of :data:`TARGETS`, ``horizon`` the steps of commands predicted per decision (action
    chunking, 1 = none) and ``ensemble_decay`` ACT's ``m`` (1/step, in [-1, 1]) weighting the
    overlapping chunks' predictions."""

    learner: str = "phase"
    hidden: int = 128
    head: int = 128
    phase_embedding: int = 16
    leg_embedding: int = 8
    target: str = "absolute"
    horizon: int = 1
    ensemble_decay: float = 0.01

    def __post_init__(self) -> None:
        if self.learner not in LEARNERS:
            raise ValueError(f"learner must be one of {LEARNERS}, got {self.learner!r}")
        if self.target not in TARGETS:
            raise ValueError(f"target must be one of {TARGETS}, got {self.target!r}")
        for name in ("hidden", "head", "phase_embedding", "leg_embedding", "horizon"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an int >= 1, got {value!r}")
        m = self.ensemble_decay
        if isinstance(m, bool) or not isinstance(m, int | float) or not -1.0 <= m <= 1.0:
            raise ValueError(f"ensemble_decay must be a number in [-1, 1] (1/step), got {m!r}")

    @property
    def state_size(self) -> int:
        """Width of a policy's state per env: the GRU's, then (chunking) the pending chunks'
        weighted sums of commands (``horizon`` x 8) and their weights (``horizon``)."""
        extra = 0 if self.horizon == 1 else self.horizon * (N_JOINTS + 1)
        return self.hidden + extra


class SequenceNet(torch.nn.Module):
    """GRU over normalised observations; an action head on its state (and, for the phase
    student, on the embeddings of its own phase and leg predictions). With action chunking the
    head's output and the normalisers hold ``horizon`` x ``action_size`` entries, the step
    offset major."""

    def __init__(self, config: SequenceConfig, obs_size: int, action_size: int) -> None:
        super().__init__()
        self.config = config
        self.register_buffer("obs_mean", torch.zeros(obs_size))
        self.register_buffer("obs_std", torch.ones(obs_size))
        out_size = action_size * config.horizon
        self.register_buffer("target_mean", torch.zeros(out_size))  # rad
        self.register_buffer("target_std", torch.ones(out_size))  # rad
        self.gru = torch.nn.GRU(obs_size, config.hidden, batch_first=True)
        head_in = config.hidden
        if config.learner == "phase":
            self.phase_head = torch.nn.Linear(config.hidden, N_PHASES)
            self.leg_head = torch.nn.Linear(config.hidden, N_LEGS)
            self.phase_embed = torch.nn.Linear(N_PHASES, config.phase_embedding, bias=False)
            self.leg_embed = torch.nn.Linear(N_LEGS, config.leg_embedding, bias=False)
            head_in += config.phase_embedding + config.leg_embedding
        self.action_head = torch.nn.Sequential(
            torch.nn.Linear(head_in, config.head),
            torch.nn.Tanh(),
            torch.nn.Linear(config.head, out_size),
        )

    def forward(
        self, obs: torch.Tensor, hidden: torch.Tensor | None = None
    ) -> dict[str, torch.Tensor]:
        """``obs`` (batch, time, obs_size) raw -> ``{"target"}`` (batch, time, horizon x
        actions; the normalised output, see :meth:`command`), ``"hidden"`` (1, batch, hidden)
        and for the phase student ``"phase_logits"`` (.., 9) and ``"leg_logits"`` (.., 4)."""
        x = (obs - self.obs_mean) / self.obs_std
        features, hidden = self.gru(x, hidden)
        out = {"hidden": hidden}
        head_in = features
        if self.config.learner == "phase":
            out["phase_logits"] = self.phase_head(features)
            out["leg_logits"] = self.leg_head(features)
            phase = self.phase_embed(torch.softmax(out["phase_logits"], dim=-1))
            leg = self.leg_embed(torch.softmax(out["leg_logits"], dim=-1))
            head_in = torch.cat([features, phase, leg], dim=-1)
        out["target"] = self.action_head(head_in)
        return out

    def reference(self, obs: torch.Tensor) -> torch.Tensor:
        """What the output is relative to (rad): zeros, or the observed motor angles."""
        motors = obs[..., MOTORS]
        return motors if self.config.target == "motor" else torch.zeros_like(motors)

    def command(self, obs: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Motor angles commanded (rad, unclipped) for the normalised output ``target``: shape
        (.., actions), or with chunking (.., horizon, actions), the commands of the steps
        after the one ``obs`` is observed at."""
        value = self.target_mean + self.target_std * target
        if self.config.horizon == 1:
            return self.reference(obs) + value
        chunk = value.reshape(*value.shape[:-1], self.config.horizon, -1)
        return self.reference(obs).unsqueeze(-2) + chunk


def _box(low: Any, high: Any) -> gym.spaces.Box:
    return gym.spaces.Box(
        np.asarray(low, dtype=np.float32), np.asarray(high, dtype=np.float32), dtype=np.float32
    )


class SequencePolicy:
    """A :class:`SequenceNet` with the spaces of its env and stable-baselines3's ``predict``."""

    def __init__(
        self,
        net: SequenceNet,
        observation_space: gym.spaces.Box,
        action_space: gym.spaces.Box,
    ) -> None:
        self.net = net.eval()
        self.observation_space = observation_space
        self.action_space = action_space
        self.training_log: dict[str, Any] = {}  # what training reports (losses per epoch, ...)

    @property
    def config(self) -> SequenceConfig:
        return self.net.config

    def initial_state(self, n_envs: int = 1) -> np.ndarray:
        """The state at an episode's start: zeros, shape (1, ``n_envs``,
        :attr:`SequenceConfig.state_size`) (the GRU's hidden state, then any pending chunks)."""
        return np.zeros((1, n_envs, self.config.state_size), dtype=np.float32)

    def predict(
        self,
        observation: np.ndarray,
        state: np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One control step: ``observation`` (38,) or (n_envs, 38) -> the motor angles to
        command (rad, within the action bounds) and the next state (the GRU's, then with
        chunking the pending predictions). ``state`` None, or the rows where ``episode_start``
        is true, start from zeros. Deterministic either way."""
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        obs = obs.reshape(1, -1) if single else obs
        n = obs.shape[0]
        full = self.initial_state(n) if state is None else np.array(state, dtype=np.float32)
        if full.shape != (1, n, self.config.state_size):
            raise ValueError(
                f"state must have shape {(1, n, self.config.state_size)}, got {full.shape}"
            )
        if episode_start is not None:
            full[:, np.asarray(episode_start, dtype=bool).reshape(n)] = 0.0
        hidden = np.ascontiguousarray(full[..., : self.config.hidden])
        with torch.no_grad():
            x = torch.from_numpy(obs).unsqueeze(1)  # (n, 1, obs)
            out = self.net(x, torch.from_numpy(hidden))
            command = self.net.command(x, out["target"])[:, 0].numpy()
        state = out["hidden"].numpy()
        if self.config.horizon > 1:
            command, pending = self._ensemble(full[0, :, self.config.hidden :], command)
            state = np.concatenate([state, pending[None]], axis=-1)
        action = np.clip(command, self.action_space.low, self.action_space.high)
        return (action[0] if single else action), state

    def _ensemble(self, pending: np.ndarray, chunk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """ACT's temporal ensembling. ``pending`` (n, horizon x 9): per env the weighted sums of
        the commands predicted so far for the steps from the previous one on, then their
        weights; ``chunk`` (n, horizon, 8) this step's prediction. Moves the sums on one step
        (each prediction a step older, its weight times ``exp(m)``: ``exp(-m i)`` with i = 0 the
        oldest), adds ``chunk`` at weight 1; returns this step's commands and the new sums."""
        h, a = self.config.horizon, chunk.shape[-1]
        n = len(chunk)
        sums = pending[:, : h * a].reshape(n, h, a)
        weights = pending[:, h * a :]
        grow = np.float32(np.exp(self.config.ensemble_decay))
        sums = np.concatenate([sums[:, 1:], np.zeros((n, 1, a), np.float32)], axis=1) * grow
        weights = np.concatenate([weights[:, 1:], np.zeros((n, 1), np.float32)], axis=1) * grow
        sums, weights = sums + chunk, weights + 1.0
        command = sums[:, 0] / weights[:, :1]
        return command, np.concatenate([sums.reshape(n, h * a), weights], axis=-1)

    def save(self, path: str | Path) -> Path:
        """Write ``path`` (.zip): ``config.json`` (shape, spaces, training log) and
        ``weights.pt`` (the state dict)."""
        path = Path(path).with_suffix(".zip")
        path.parent.mkdir(parents=True, exist_ok=True)
        config = {
            "format": FORMAT,
            "net": dataclasses.asdict(self.config),
            "obs_low": self.observation_space.low.tolist(),
            "obs_high": self.observation_space.high.tolist(),
            "action_low": self.action_space.low.tolist(),
            "action_high": self.action_space.high.tolist(),
            "training_log": self.training_log,
        }
        weights = io.BytesIO()
        torch.save(self.net.state_dict(), weights)
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
            archive.writestr("config.json", json.dumps(config, indent=1))
            archive.writestr("weights.pt", weights.getvalue())
        return path

    @classmethod
    def load(cls, path: str | Path, device: str = "cpu") -> SequencePolicy:
        """A policy written by :meth:`save` (on the CPU; ``device`` for SB3's signature)."""
        if device != "cpu":
            raise ValueError(f"a SequencePolicy runs on the CPU, got device {device!r}")
        with zipfile.ZipFile(Path(path).with_suffix(".zip")) as archive:
            config = json.loads(archive.read("config.json"))
            weights = torch.load(
                io.BytesIO(archive.read("weights.pt")), map_location="cpu", weights_only=True
            )
        if config.get("format") != FORMAT:
            raise ValueError(f"{path}: format {config.get('format')!r}, this code reads {FORMAT}")
        obs_space = _box(config["obs_low"], config["obs_high"])
        action_space = _box(config["action_low"], config["action_high"])
        net = SequenceNet(
            SequenceConfig(**config["net"]), obs_space.shape[0], action_space.shape[0]
        )
        net.load_state_dict(weights)
        policy = cls(net, obs_space, action_space)
        policy.training_log = config.get("training_log", {})
        return policy
