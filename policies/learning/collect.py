"""``bert-crawl collect``: a Minari dataset of expert (thesis controller) episodes.

    bert-crawl collect --suite rough --episodes 32 --dataset-id bert/crawl-rough/expert-v0

    import minari
    dataset = minari.load_dataset("bert/crawl-rough/expert-v0")
    env = dataset.recover_environment()          # BertCrawl-v0 with the suite's terrains

**Environment.** The dataset's env spec is ``BertCrawlSuite-v0`` with entry point
:func:`policies.learning.residual.make_suite_env` and kwargs ``{"terrain_suite": SUITE,
"resample_terrain_seed": True, "time_limit": S}``: plain BertCrawl-v0 (actions = desired motor
angles, rad) whose terrain is one suite entry per episode. Episode ``i`` is reset with seed
``seed + i`` and ``options={"terrain_index": i % len(suite)}`` (both stored in the episode
metadata): the suite is covered evenly, each episode on a fresh terrain seed of that entry's
kind and difficulty (drawn from the episode's seed), so the suite's own seeded entries stay
held out for evaluating what is learnt from the data. ``env.reset(seed=..., options=...)``
with the stored values and the stored actions reproduce the observations.

**Data** per episode (Minari's layout: T actions, T+1 observations and infos): observations
(38 floats, see ``BertCrawl-v0``), actions (rad), rewards, terminations, truncations and the
numeric infos (``stability_margin`` m, ``support_feet``, ``contact``, ``contact_forces`` N,
``trunk_position`` m, ``trunk_rpy`` rad, ``distance`` m, ``reward_<term>``, ...), every value
finite (with no foot down ``stability_margin`` is minus the distance from the CoG to the nearest
foot: filter on ``support_feet`` rather than on infinities). The dataset metadata holds
``bert_gym``: the env id, entry point and kwargs, the suite, the seeds and each episode's
terrain spec.

**Safety.** Episodes are collected in worker processes and kept in memory; the dataset is
written under a temporary Minari root *inside* the real one (a hidden folder
``.collect-tmp-<pid>-<uuid>``, which Minari's listings skip, on the same file system as the
destination) and moved into place with one ``os.rename``, so an interrupted collection leaves
either no dataset or a complete one. A hard kill (SIGKILL, power loss) during the write can
leave that hidden folder behind; the next ``collect`` into the same root removes every such
folder whose process is gone (a live collector's is left alone). The Minari root is ``--out``
if given, else ``MINARI_DATASETS_PATH``, else ``~/.minari/datasets``; a relative root is taken
relative to the current directory.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing as mp
import os
import shutil
import signal
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

import terrains
from policies.usage import EXIT_USAGE, UsageError, check_int, check_positive

SUITE_ENV_ID = "BertCrawlSuite-v0"  # id of the dataset's env spec (not in gym's registry)
SUITE_ENTRY_POINT = "bert_gym.wrappers:make_suite_env"
ALGORITHM_NAME = "CrawlPolicy (thesis controller, Federigi 2017)"


def env_spec_for(suite: str, time_limit: float):
    """The :class:`gymnasium.envs.registration.EnvSpec` stored with the dataset."""
    from gymnasium.envs.registration import EnvSpec

    kwargs = {"terrain_suite": suite, "resample_terrain_seed": True, "time_limit": time_limit}
    return EnvSpec(id=SUITE_ENV_ID, entry_point=SUITE_ENTRY_POINT, kwargs=kwargs)


def _stack_infos(infos: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    """List of step infos -> dict of arrays (numeric keys only; the terrain spec goes to the
    episode metadata)."""
    keys = [k for k, v in infos[0].items() if not isinstance(v, dict | str)]
    return {k: np.stack([np.asarray(info[k]) for info in infos]) for k in keys}


def collect_episode(job: tuple[dict[str, Any], int, int]) -> dict[str, Any]:
    """Run the expert for one episode. ``job`` = (env kwargs, seed, terrain index). Returns the
    arrays of a :class:`minari.data_collector.EpisodeBuffer` plus the terrain spec."""
    import gymnasium as gym

    from policies.crawl.policy import CrawlPolicy

    env_kwargs, seed, index = job
    spec = env_spec_for(env_kwargs["terrain_suite"], env_kwargs["time_limit"])
    env = gym.make(spec)
    policy = CrawlPolicy()
    options = {"terrain_index": index}
    obs, info = env.reset(seed=seed, options=options)
    observations, actions, rewards, terms, truncs, infos = [obs], [], [], [], [], [info]
    state = None
    done = False
    while not done:
        action, state = policy.predict(obs, state=state, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        observations.append(obs)
        actions.append(action)
        rewards.append(reward)
        terms.append(terminated)
        truncs.append(truncated)
        infos.append(info)
    env.close()
    return {
        "seed": seed,
        "options": options,
        "terrain": infos[0]["terrain"],
        "observations": np.stack(observations),
        "actions": np.stack(actions),
        "rewards": np.asarray(rewards, dtype=np.float64),
        "terminations": np.asarray(terms, dtype=bool),
        "truncations": np.asarray(truncs, dtype=bool),
        "infos": _stack_infos(infos),
    }


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the parent, which stops the pool and writes nothing."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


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
    """The Minari datasets root now in use (``MINARI_DATASETS_PATH`` or ``~/.minari/datasets``)."""
    from minari.storage.datasets_root_dir import get_dataset_path

    return Path(get_dataset_path()).expanduser().resolve()


TMP_PREFIX = ".collect-tmp-"  # hidden temporary roots inside the Minari root: PREFIX<pid>-<uuid>


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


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
        if pid.isdigit() and not _process_alive(int(pid)):
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


def write_dataset(
    dataset_id: str, episodes: list[dict[str, Any]], suite: str, time_limit: float
) -> Path:
    """Write ``episodes`` as Minari dataset ``dataset_id`` in the current root, atomically:
    built under a temporary root beside it, then moved into place by one rename."""
    from minari import create_dataset_from_buffers
    from minari.data_collector import EpisodeBuffer
    from minari.dataset.minari_dataset import parse_dataset_id
    from minari.namespace import create_namespace, list_local_namespaces

    root = minari_root()
    final = root / dataset_id
    if final.exists():
        raise FileExistsError(f"dataset {dataset_id!r} already exists in {root}")
    spec = env_spec_for(suite, time_limit)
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
    tmp_root = root / f"{TMP_PREFIX}{os.getpid()}-{uuid.uuid4().hex}"
    try:
        with _minari_root(tmp_root):
            dataset = create_dataset_from_buffers(
                dataset_id,
                buffers,
                env=spec,
                eval_env=spec,
                algorithm_name=ALGORITHM_NAME,
                data_format="hdf5",
                author="bert-gym",
                author_email="bert-gym@users.noreply.github.com",
                code_permalink="https://github.com/bert-gym/bert-gym/blob/main/policies/learning/collect.py",
                description=f"Expert episodes of the thesis controller on the {suite!r} suite.",
            )
            dataset.storage.update_metadata(
                {
                    "bert_gym": {
                        "env_id": SUITE_ENV_ID,
                        "entry_point": SUITE_ENTRY_POINT,
                        "env_kwargs": dict(spec.kwargs),
                        "base_env_id": "BertCrawl-v0",
                        "suite": suite,
                        "seeds": [ep["seed"] for ep in episodes],
                        "terrains": [ep["terrain"] for ep in episodes],
                    }
                }
            )
        namespace = parse_dataset_id(dataset_id)[0]
        if namespace is not None and namespace not in list_local_namespaces():
            create_namespace(namespace)
        final.parent.mkdir(parents=True, exist_ok=True)
        os.rename(tmp_root / dataset_id, final)  # atomic on one file system
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    return final


def collect(
    dataset_id: str,
    suite: str = "rough",
    episodes: int = 16,
    workers: int = 1,
    time_limit: float = 120.0,
    seed: int = 0,
    progress: bool = True,
) -> Path:
    """Collect ``episodes`` expert episodes (``workers`` processes) and write the dataset into
    the current Minari root; returns its folder. Raises ``ValueError``/``FileExistsError`` on
    bad input before any work."""
    from minari.dataset.minari_dataset import parse_dataset_id
    from minari.storage.datasets_root_dir import get_dataset_path
    from tqdm import tqdm

    entries = terrains.suite(suite)
    episodes = check_int("episodes", episodes, 1)
    workers = check_int("workers", workers, 1)
    seed = check_int("seed", seed, 0)
    time_limit = check_positive("time_limit", time_limit)
    try:
        parse_dataset_id(dataset_id)
    except Exception as err:  # minari raises assorted errors on malformed ids
        raise ValueError(f"bad dataset id {dataset_id!r}: {err}") from None
    if Path(get_dataset_path(dataset_id)).exists():
        raise FileExistsError(f"dataset {dataset_id!r} already exists in {minari_root()}")
    remove_stale_temporaries(minari_root())
    env_kwargs = {"terrain_suite": suite, "time_limit": float(time_limit)}
    jobs = [(env_kwargs, seed + i, i % len(entries)) for i in range(episodes)]
    bar = tqdm(total=episodes, unit="ep", desc="collect", disable=not progress)
    if workers == 1:
        results = []
        for job in jobs:
            results.append(collect_episode(job))
            bar.update()
    else:
        pool = mp.get_context("spawn").Pool(workers, initializer=_ignore_sigint)
        try:
            results = []
            for ep in pool.imap(collect_episode, jobs):
                results.append(ep)
                bar.update()
            pool.close()
        finally:
            pool.terminate()
            pool.join()
    bar.close()
    return write_dataset(dataset_id, results, suite, float(time_limit))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``bert-crawl collect``."""
    parser.add_argument("--suite", default="rough", help="terrain suite (default rough)")
    parser.add_argument("--episodes", type=int, default=16, help="number of episodes")
    parser.add_argument(
        "--dataset-id", default="bert/crawl-rough/expert-v0", help="Minari dataset id"
    )
    parser.add_argument("--workers", type=int, default=1, help="worker processes")
    parser.add_argument(
        "--time-limit", type=float, default=120.0, help="episode length, s (default 120)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    parser.add_argument("--out", default=None, help="Minari root (default MINARI_DATASETS_PATH)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """Collect and write the dataset; returns the exit status."""
    try:  # the options by their command-line names, before any work
        check_int("--episodes", args.episodes, 1)
        check_int("--workers", args.workers, 1)
        check_int("--seed", args.seed, 0)
        check_positive("--time-limit", args.time_limit)
    except UsageError as err:
        sys.stderr.write(f"bert-crawl collect: error: {err}\n")
        return EXIT_USAGE
    out = os.environ.get("MINARI_DATASETS_PATH") if args.out is None else args.out
    root = contextlib.nullcontext() if out is None else _minari_root(Path(out))
    t0 = time.perf_counter()
    try:
        with root:
            path = collect(
                args.dataset_id,
                suite=args.suite,
                episodes=args.episodes,
                workers=args.workers,
                time_limit=args.time_limit,
                seed=args.seed,
                progress=not args.no_progress,
            )
    except (ValueError, FileExistsError) as err:
        sys.stderr.write(f"bert-crawl collect: error: {err}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("bert-crawl collect: interrupted; no dataset written\n")
        return 130
    wall = time.perf_counter() - t0
    print(f"wrote {args.dataset_id} ({args.episodes} episodes) to {path} in {wall:.1f} s")
    return 0
