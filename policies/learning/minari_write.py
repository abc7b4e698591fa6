"""Writing a ``bert-crawl collect`` dataset into a Minari root: atomically, and never at the cost
of the episodes collected.

The dataset is built under a hidden temporary root *inside* the Minari root
(``.collect-tmp-<pid>-<uuid>``: same file system, skipped by Minari's listings) and moved into
place by one ``os.rename``: an interrupted write leaves no dataset or a complete one. A hard
kill can leave the temporary root behind; the next collect removes those whose process is gone
(:func:`remove_stale_temporaries`). If another collect wrote the same dataset id meanwhile,
this one's dataset is kept under ``.collect-kept-<uuid>`` (a Minari root of its own) and
:class:`DatasetTaken` says where.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from policies.learning.collect_env import SUITE_ENV_ID, env_spec_for
from policies.writable import process_alive

ALGORITHM_NAME = "CrawlPolicy (thesis controller, Federigi 2017)"
KEPT_PREFIX = ".collect-kept-"  # a race's loser's dataset, a Minari root: PREFIX<uuid>


class DatasetTaken(FileExistsError):
    """Another collect wrote the dataset id first; this one's dataset is in ``kept``."""

    def __init__(self, dataset_id: str, kept: Path, episodes: int) -> None:
        super().__init__(
            f"dataset {dataset_id!r} was written by another collect while this one ran; this "
            f"run's {episodes} episodes are kept in {kept} (MINARI_DATASETS_PATH={kept} loads "
            "them; move them under another id)"
        )
        self.kept = kept


@contextlib.contextmanager
def _minari_root(path: Path) -> Iterator[None]:
    """Point Minari (which reads ``MINARI_DATASETS_PATH`` at every call) at ``path``, made
    absolute: Minari joins a relative root onto paths that already hold it."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(Path(path).expanduser().resolve())
    try:
        yield
    finally:
        if old is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def minari_root() -> Path:
    """The Minari datasets root now in use (``MINARI_DATASETS_PATH`` or ``~/.minari/datasets``,
    as Minari's ``get_dataset_path`` reads it, without creating it)."""
    root = os.environ.get("MINARI_DATASETS_PATH")
    default = Path("~") / ".minari" / "datasets"
    return Path(default if root is None else root).expanduser().resolve()


TMP_PREFIX = ".collect-tmp-"  # hidden temporary roots inside the Minari root: PREFIX<pid>-<uuid>


def remove_stale_temporaries(root: Path) -> list[Path]:
    """Delete the temporary roots in ``root`` that a killed ``collect`` left behind (those whose
    process no longer runs); returns what was removed."""
    removed = []
    if not root.is_dir():
        return removed
    for path in root.iterdir():
        if not (path.is_dir() and path.name.startswith(TMP_PREFIX)):
            continue
        pid = path.name[len(TMP_PREFIX) :].split("-", 1)[0]
        if pid.isdigit() and not process_alive(int(pid)):
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


def _episode_metadata(ep: dict[str, Any]) -> dict[str, Any]:
    """What an episode's HDF5 attributes hold beyond Minari's seed and options (scalars and
    strings only: the terrain spec as JSON)."""
    return {
        "crossed": bool(ep["crossed"]),
        "status": ep["status"],
        "distance": float(ep["distance"]),
        "goal": float(ep["goal"]),
        "sim_time": float(ep["sim_time"]),
        "attempt": int(ep["attempt"]),
        "action_noise": float(ep["action_noise"]),
        "terrain": json.dumps(ep["terrain"]),
    }


def write_dataset(
    dataset_id: str,
    episodes: list[dict[str, Any]],
    suite: str | list[dict[str, Any]],
    time_limit: float,
    tier: str = "expert",
    only_crossed: bool = False,
    runs: list[dict[str, Any]] | None = None,
    label: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
) -> Path:
    """Write ``episodes`` as Minari dataset ``dataset_id`` in the current root, atomically:
    built under a temporary root beside it, then moved into place by one rename. ``suite`` is
    a suite name or a suite file's specs (``label`` its name); ``runs`` the outcomes
    (``crossed``) of every episode run (default ``episodes``), retries included; ``env_kwargs``
    the env arguments of ``--env-kwargs`` (:func:`env_spec_for`). Raises
    :class:`DatasetTaken` (the dataset kept elsewhere) if the id is taken."""
    root = minari_root()
    label = suite if isinstance(suite, str) else (label or "custom")
    runs = episodes if runs is None else runs
    spec = env_spec_for(suite, time_limit, env_kwargs)
    tmp_root = root / f"{TMP_PREFIX}{os.getpid()}-{uuid.uuid4().hex}"
    try:
        with _minari_root(tmp_root):
            dataset = _build(dataset_id, episodes, spec, tier, label, only_crossed)
            dataset.storage.update_episode_metadata(
                [_episode_metadata(ep) for ep in episodes], range(len(episodes))
            )
            meta = _bert_gym_metadata(spec, label, tier, only_crossed, episodes, runs)
            dataset.storage.update_metadata({"bert_gym": meta})
        return _move_into_place(root, tmp_root, dataset_id, len(episodes))
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)


def _noise(episodes: list[dict[str, Any]]) -> float:
    return float(episodes[0]["action_noise"])


def _build(
    dataset_id: str,
    episodes: list[dict[str, Any]],
    spec: Any,
    tier: str,
    label: str,
    only_crossed: bool,
) -> Any:
    """Create the dataset from the episodes' buffers in the current (temporary) root."""
    from minari import create_dataset_from_buffers
    from minari.data_collector import EpisodeBuffer

    buffers = [
        EpisodeBuffer(
            id=i,
            seed=ep["seed"],
            options=ep["options"],
            observations=ep["observations"],
            actions=ep["actions"],
            rewards=ep["rewards"],
            terminations=ep["terminations"],
            truncations=ep["truncations"],
            infos=ep["infos"],
        )
        for i, ep in enumerate(episodes)
    ]
    noise = _noise(episodes)
    what = "the expert" if tier == "expert" else f"the expert under {noise:g} rad action noise"
    return create_dataset_from_buffers(
        dataset_id,
        buffers,
        env=spec,
        eval_env=spec,
        algorithm_name=ALGORITHM_NAME,
        data_format="hdf5",
        author="bert-gym",
        author_email="bert-gym@users.noreply.github.com",
        code_permalink="https://github.com/bert-gym/bert-gym/blob/main/policies/learning/collect.py",
        description=(
            f"{tier} tier: {what} crossing the courses of the {label!r} suite"
            + (" (crossings only)." if only_crossed else ".")
        ),
    )


def _bert_gym_metadata(
    spec: Any,
    label: str,
    tier: str,
    only_crossed: bool,
    episodes: list[dict[str, Any]],
    runs: list[dict[str, Any]],
) -> dict[str, Any]:
    """The dataset's ``bert_gym`` entry: env, suite, tier, and per episode the seeds, terrains,
    goals and crossings, with the episodes run for them (retries included)."""
    return {
        "env_id": SUITE_ENV_ID,
        "entry_point": spec.entry_point,
        "env_kwargs": dict(spec.kwargs),
        "base_env_id": "BertCrawl-v0",
        "suite": label,
        "tier": tier,
        "action_noise": _noise(episodes),
        "only_crossed": bool(only_crossed),
        "seeds": [ep["seed"] for ep in episodes],
        "terrains": [ep["terrain"] for ep in episodes],
        "goals": [ep["goal"] for ep in episodes],
        "crossed": [bool(ep["crossed"]) for ep in episodes],
        "runs": len(runs),
        "crossed_runs": sum(bool(ep["crossed"]) for ep in runs),
    }


def _move_into_place(root: Path, tmp_root: Path, dataset_id: str, episodes: int) -> Path:
    """Rename the dataset built in ``tmp_root`` to its place in ``root``; if the id was taken
    meanwhile, keep the temporary root as ``.collect-kept-<uuid>`` and raise DatasetTaken."""
    from minari.dataset.minari_dataset import parse_dataset_id
    from minari.namespace import create_namespace, list_local_namespaces

    final = root / dataset_id
    namespace = parse_dataset_id(dataset_id)[0]
    if namespace is not None and namespace not in list_local_namespaces():
        create_namespace(namespace)
    final.parent.mkdir(parents=True, exist_ok=True)
    try:
        if final.exists():
            raise FileExistsError(final)
        os.rename(tmp_root / dataset_id, final)  # atomic on one file system
    except OSError:
        if not final.exists():
            raise
        kept = root / f"{KEPT_PREFIX}{uuid.uuid4().hex}"
        os.rename(tmp_root, kept)
        raise DatasetTaken(dataset_id, kept, episodes) from None
    return final
