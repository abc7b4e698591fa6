"""Saved policies: a stable-baselines3 ``.zip`` with a JSON sidecar naming its algorithm and env.

The sidecar ``model.json`` beside ``model.zip`` is ``{"algo": "ppo"|"sac"|"td3"|"sequence",
"env_id": ..., "env_kwargs": {...}}``: what it takes to rebuild the env the model was trained in
(``"td3"``: an offline learner's, :mod:`policies.learning.offline`; ``"sequence"``: a recurrent
:class:`policies.sequence.SequencePolicy`, whose ``predict`` carries its state across steps as
SB3's recurrent policies do).
:func:`save_model` writes both, :func:`load_model` reads both, :func:`resolve_policy` turns a
``--policy`` argument (``"expert"`` or a path) into a :class:`PolicySpec` and
:func:`load_policy` into an object with stable-baselines3's ``predict``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Final

from policies.usage import UsageError

ALGOS = ("ppo", "sac")  # stable-baselines3 algorithms a sidecar may name
SEQUENCE_ALGO = "sequence"  # policies.sequence.SequencePolicy (not stable-baselines3)
OFFLINE_ALGO = "td3"  # SB3 TD3: the offline learners' models (policies.learning.offline)
SIDECAR_ALGOS = (*ALGOS, OFFLINE_ALGO, SEQUENCE_ALGO)  # what a sidecar's "algo" may be
EXPERT_ENV_ID = "BertCrawl-v0"  # env of the expert and default env of a sidecar
# ``--param robot=env``: the expert is told the env's robot (its ``robot=`` argument)
ENV_ROBOT: Final[str] = "env"
PARAM_HELP: Final[str] = (
    "a keyword of the expert (CrawlPolicy), KEY=VALUE with VALUE as JSON or a plain string; "
    "repeatable. E.g. --param sm_threshold=0.035, --param robot=hardware_2023, --param "
    '\'robot={"knee": "outside"}\'; --param robot=env tells the expert the env\'s robot '
    "(--env-kwargs' robot, the nominal one under randomize). Default: the thesis' model"
)


def algo_class(algo: str) -> Any:
    """The class of ``algo`` (one of :data:`SIDECAR_ALGOS`), with ``load(path, device)``."""
    if algo not in SIDECAR_ALGOS:
        raise UsageError(f"algo must be one of {SIDECAR_ALGOS}, got {algo!r}")
    if algo == SEQUENCE_ALGO:
        from policies.sequence import SequencePolicy

        return SequencePolicy
    import stable_baselines3

    classes = {"ppo": stable_baselines3.PPO, "sac": stable_baselines3.SAC}
    return {**classes, OFFLINE_ALGO: stable_baselines3.TD3}[algo]


def save_model(model: Any, path: Path, algo: str, env_id: str, env_kwargs: dict[str, Any]) -> Path:
    """Save ``model`` to ``path`` (.zip) with its sidecar ``path.with_suffix('.json')``."""
    path = Path(path).with_suffix(".zip")
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    sidecar = {"algo": algo, "env_id": env_id, "env_kwargs": env_kwargs}
    path.with_suffix(".json").write_text(json.dumps(sidecar, indent=2) + "\n")
    return path


def load_model(path: str | Path) -> tuple[Any, dict[str, Any]]:
    """Load a model saved by :func:`save_model`; returns ``(model, sidecar dict)``."""
    path = Path(path).with_suffix(".zip")
    sidecar = json.loads(path.with_suffix(".json").read_text())
    return algo_class(sidecar["algo"]).load(path, device="cpu"), sidecar


@dataclasses.dataclass(frozen=True)
class PolicySpec:
    """What to run: ``"expert"`` or a saved stable-baselines3 model and its sidecar JSON."""

    name: str  # "expert" or the model path
    algo: str | None = None  # "ppo" | "sac" | "td3" | "sequence" for a saved model
    env_id: str = EXPERT_ENV_ID
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    # the expert's CrawlPolicy keywords (plain JSON), e.g. {"robot": "hardware_2023"}
    params: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def is_expert(self) -> bool:
        return self.algo is None


def resolve_policy(policy: str) -> PolicySpec:
    """``"expert"`` or a path to an SB3 ``.zip`` with a sidecar ``.json``
    (``{"algo": "ppo"|"sac"|"td3"|"sequence", "env_id": ..., "env_kwargs": {...}}``) ->
    :class:`PolicySpec`.

    Raises :class:`UsageError` (one line) if the files are missing or unreadable."""
    if policy == "expert":
        return PolicySpec("expert")
    path = Path(policy)
    if path.is_dir():
        raise UsageError(
            f"policy {policy!r} is a directory; give the model's .zip file (or 'expert')"
        )
    if not path.is_file():
        raise UsageError(f"policy file {policy!r} does not exist (or use 'expert')")
    sidecar = path.with_suffix(".json")
    if not sidecar.is_file():
        raise UsageError(f"policy {policy!r} has no sidecar {sidecar.name!r}")
    try:
        meta = json.loads(sidecar.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise UsageError(f"cannot read policy sidecar {str(sidecar)!r}: {err}") from None
    if not isinstance(meta, dict) or meta.get("algo") not in SIDECAR_ALGOS:
        raise UsageError(f"policy sidecar {str(sidecar)!r} needs 'algo' in {SIDECAR_ALGOS}")
    env_id = meta.get("env_id", EXPERT_ENV_ID)
    env_kwargs = meta.get("env_kwargs", {})
    if not isinstance(env_id, str) or not isinstance(env_kwargs, dict):
        raise UsageError(
            f"policy sidecar {str(sidecar)!r}: 'env_id' must be a string, 'env_kwargs' a dict"
        )
    import gymnasium

    import bert_gym  # noqa: F401  (registers the envs)

    if env_id not in gymnasium.registry:
        raise UsageError(f"policy sidecar {str(sidecar)!r}: unknown env_id {env_id!r}")
    spec = PolicySpec(str(path.resolve()), meta["algo"], env_id, dict(env_kwargs))
    try:
        load_policy(spec)
    except ImportError as err:
        raise UsageError(f"cannot load policy {policy!r}: {err}") from None
    except AttributeError as err:  # SAC.load of a PPO zip: no attribute 'actor', and the like
        raise UsageError(
            f"cannot load policy {policy!r} as {meta['algo']!r}, the algo its sidecar names: "
            f"the .zip holds another algorithm's model ({_first_line(err)})"
        ) from None
    except Exception as err:  # a corrupt zip raises anything from zipfile to torch
        raise UsageError(f"cannot load policy {policy!r}: {_first_line(err)}") from None
    return spec


def _first_line(err: BaseException) -> str:
    return str(err).splitlines()[0] if str(err) else type(err).__name__


def check_policy_env(spec: PolicySpec, terrain: dict[str, Any], time_limit: float) -> None:
    """Build the env ``spec`` runs in (its sidecar's ``env_id`` and ``env_kwargs``, with
    ``terrain`` and ``time_limit`` s) and hold a saved model's spaces against the env's:
    :class:`UsageError` naming the difference, before any episode runs."""
    import gymnasium

    import bert_gym  # noqa: F401  (registers the envs)

    kwargs = {**spec.env_kwargs, "terrain": terrain, "time_limit": time_limit}
    where = "" if spec.is_expert else f" (policy {spec.name!r}: its sidecar's env_kwargs)"
    try:
        env = gymnasium.make(spec.env_id, **kwargs)
    except (TypeError, ValueError) as err:
        raise UsageError(f"cannot make {spec.env_id}{where}: {_first_line(err)}") from None
    try:
        if not spec.is_expert:
            model = load_policy(spec)
            for name in ("observation_space", "action_space"):
                problem = _space_mismatch(getattr(model, name), getattr(env, name))
                if problem is not None:
                    raise UsageError(
                        f"policy {spec.name!r} does not fit {spec.env_id}: its {name} is "
                        f"{problem}; was it trained on another env?"
                    )
    finally:
        env.close()


def _space_mismatch(model_space: Any, env_space: Any) -> str | None:
    """How a model's space differs from the env's (None if it fits)."""
    import numpy as np

    if type(model_space) is not type(env_space):
        return f"a {type(model_space).__name__}, the env's a {type(env_space).__name__}"
    shape, env_shape = getattr(model_space, "shape", None), getattr(env_space, "shape", None)
    if shape != env_shape:
        return f"of shape {shape}, the env's {env_shape}"
    for bound in ("low", "high"):
        if hasattr(env_space, bound):
            ours, theirs = getattr(model_space, bound), getattr(env_space, bound)
            if not np.allclose(ours, theirs, equal_nan=True):
                return f"bounded otherwise ({bound} differs from the env's)"
    return None


def parse_policy_params(items: Sequence[str] | None, option: str = "--param") -> dict[str, Any]:
    """``--param KEY=VALUE`` items (None: none) as a dict: each VALUE read as JSON where it is
    JSON (numbers, true/false, null, objects), else kept as the string (a preset name)."""
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"{option} must be KEY=VALUE, got {item!r}")
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            value = text
        out[key.strip()] = value
    return out


def expert_params(
    spec: PolicySpec, params: Mapping[str, Any], env_kwargs: Mapping[str, Any]
) -> dict[str, Any]:
    """``params`` for the expert of ``spec`` (:class:`policies.crawl.policy.CrawlPolicy`'s
    keywords), checked by making one: ``robot`` :data:`ENV_ROBOT` becomes the env's robot
    (``env_kwargs["robot"]``, the thesis' Bert without one). A saved model takes none.
    :class:`UsageError` (one line) otherwise."""
    if not params:
        return {}
    if not spec.is_expert:
        raise UsageError(f"--param sets the expert's parameters; policy {spec.name!r} takes none")
    out = dict(params)
    if out.get("robot") == ENV_ROBOT:
        out["robot"] = env_kwargs.get("robot", "thesis")
    from policies.crawl.policy import CrawlPolicy

    try:
        CrawlPolicy(**out)
    except (TypeError, ValueError) as err:
        raise UsageError(f"--param: {_first_line(err)}") from None
    return out


def load_policy(spec: PolicySpec) -> Any:
    """The policy object (``predict`` with stable-baselines3's signature); the expert with
    ``spec.params``."""
    if spec.is_expert:
        from policies.crawl.policy import CrawlPolicy

        return CrawlPolicy(**spec.params)
    return _load_sb3(spec.name, spec.algo)


@functools.lru_cache(maxsize=4)
def _load_sb3(path: str, algo: str) -> Any:
    """A saved model, loaded once per process (on the CPU, one thread)."""
    import torch

    torch.set_num_threads(1)
    return algo_class(algo).load(path, device="cpu")
