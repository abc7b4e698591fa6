"""``bert-crawl collect``: a Minari dataset of the thesis controller crossing the courses of a
terrain suite, in D4RL-style tiers.

    bert-crawl collect --suite crossing --episodes 7                 # bert/crawl-crossing/expert-v0
    bert-crawl collect --suite crossing --episodes 7 --tier medium   # .../medium-v0
    bert-crawl collect --suite my_courses.json --dataset-id me/crawl-mine/expert-v0

    import minari
    dataset = minari.load_dataset("bert/crawl-crossing/expert-v0")
    env = dataset.recover_environment()          # BertCrawl-v0 with the suite's terrains

**Tiers** (``--tier``; the dataset id is ``bert/crawl-<suite>/<tier>-v0`` unless
``--dataset-id`` is given, ``<suite>`` a suite name or a suite file's stem):

- ``expert`` (default): the expert (:class:`policies.crawl.policy.CrawlPolicy`) as it is, and
  only episodes that cross (``--only-crossed``, on by default for this tier).
- ``medium``: the expert under Gaussian action noise: N(0, s^2) rad, s = ``--action-noise``
  (default 0.03 rad), added to each of the 8 motor angles at every step, drawn from
  ``np.random.default_rng([seed, 1])`` of the episode's seed and clipped to the action space.
  The noisy action is what is applied and what is stored; the expert sees the observations the
  noise led to and corrects for them. Every episode is kept (``--only-crossed`` keeps crossings
  only).

The dataset metadata's ``bert_gym`` says which: ``tier``, ``action_noise`` (rad, 0 for
``expert``), ``only_crossed``.

**Episodes: full crossings.** Episode ``i`` (of ``N = --episodes``) is reset with seed
``seed + i`` and ``options={"terrain_index": i % len(suite)}``, so the suite is covered evenly,
each episode on a fresh terrain seed of its entry's kind and parameters (drawn from the
episode's seed), and the suite's own seeded entries stay held out for evaluating what is learnt
from the data. It runs until the trunk has travelled the course's crossing goal
(``info["distance"] >= crossing_goal(spec)``), a fall, a controller stop or the time limit
(default 420 s, as ``bert-crawl evaluate``), ended and classified by the evaluation's own
functions (:mod:`policies.evaluation.episodes`, :func:`policies.evaluation.records.classify`).
The env does not end an episode at the goal, so the collector marks its last step truncated (a
fall is ``terminations[-1]``). With ``--only-crossed`` an episode that did not cross is run
again on seed ``seed + i + k N`` (k = 1, 2: three tries at most, so at most 3N episodes run) on
the same course; an episode without a crossing after that is left out, with a message naming
its course, and the exit status is 1 (the dataset holds the crossings; none: no dataset).

**Environment.** The dataset's env spec is ``BertCrawlSuite-v0``: for a suite name,
:func:`bert_gym.wrappers.make_suite_env` with kwargs ``{"terrain_suite": SUITE,
"resample_terrain_seed": True, "time_limit": S}``; for a suite file,
:func:`policies.learning.collect_env.make_specs_env` with ``{"terrain_specs": [...], ...}``.
``env.reset(seed=..., options=...)`` with an episode's stored seed and options and its stored
actions reproduce its observations (for either tier).

**Data** per episode (Minari's layout: T actions, T+1 observations and infos): observations
(38 floats, see ``BertCrawl-v0``), actions (rad), rewards, terminations, truncations and the
numeric infos, each an array of T+1 (index 0 from the reset): the base env's
(``stability_margin``, the true SM, m; ``support_feet``, ``contact``, ``contact_forces`` N,
``trunk_position`` m, ``trunk_rpy`` rad, ``distance`` m, ``reward_<term>``, ...) and the
expert's telemetry for the action of each step: ``expert_phase`` (int,
:class:`policies.crawl.fsm.Phase`), ``expert_leg`` (int, the selected leg, FR, FL, RL, RR = 0-3;
datasets collected before it was added lack it), ``expert_action`` (8, rad, the expert's command
before the medium tier's noise; absent likewise), ``planned_speed`` (m/s) and ``planned_margin``
(the planned SM, m), NaN stored as 0. Entry ``t + 1`` belongs to ``actions[t]``
(``infos["expert_phase"][1:]`` lines up with the actions; entry 0, before any action, is -1, -1,
zeros, 0, 0). Every value is finite
(with no foot down ``stability_margin`` is minus the distance from the CoG to the nearest foot:
filter on ``support_feet`` rather than on infinities).

**Metadata.** Each episode's (``dataset.storage.get_episode_metadata``): ``seed``, ``options``,
``crossed`` (bool), ``status`` (``success``, ``fall``, ``stop``, ``timeout``, ``diverged``, as
``bert-crawl evaluate``), ``distance`` and ``goal`` (m), ``sim_time`` (s), ``attempt`` (0-2),
``action_noise`` (rad) and ``terrain``, the episode's actual terrain spec (with its drawn seed)
as a JSON string. The dataset's ``bert_gym``: the env id, entry point and kwargs, the suite,
the tier, and per episode the seeds, terrain specs, goals and ``crossed``; ``runs`` (episodes
run) and ``crossed_runs`` (of which crossed).

**Safety.** Episodes are collected in worker processes and kept in memory; the dataset is
written under a temporary Minari root *inside* the real one (a hidden folder
``.collect-tmp-<pid>-<uuid>``, which Minari's listings skip, on the same file system as the
destination) and moved into place with one ``os.rename``, so an interrupted collection leaves
either no dataset or a complete one. A hard kill (SIGKILL, power loss) during the write can
leave that hidden folder behind; the next ``collect`` into the same root removes every such
folder whose process is gone (a live collector's is left alone). The root is checked for
writing before any episode runs. If another ``collect`` wrote the same dataset id while this
one ran, this one's dataset is kept whole under ``.collect-kept-<uuid>`` in the root (a Minari
root of its own, named in the message; exit status 1) rather than lost
(:mod:`policies.learning.minari_write`). The Minari root is ``--out`` if given, else
``MINARI_DATASETS_PATH``, else ``~/.minari/datasets``; a relative root is taken relative to the
current directory.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing as mp
import os
import queue
import re
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import terrains
from policies.evaluation.courses import crossing_goal, load_suite
from policies.learning.collect_env import (
    EpisodeJob,
    check_collector_kwargs,
    collect_episode,
    env_spec_for,
)
from policies.learning.minari_write import (
    ALGORITHM_NAME,
    TMP_PREFIX,
    DatasetTaken,
    _minari_root,
    minari_root,
    remove_stale_temporaries,
    write_dataset,
)
from policies.usage import (
    EXIT_USAGE,
    UsageError,
    check_env_kwargs,
    check_int,
    check_positive,
    parse_env_kwargs,
)
from policies.writable import check_folder
from terrains.params import check_number

__all__ = [
    "ALGORITHM_NAME",
    "TMP_PREFIX",
    "EpisodeJob",
    "collect",
    "collect_episode",
    "env_spec_for",
    "minari_root",
    "remove_stale_temporaries",
    "write_dataset",
]

TIERS = ("expert", "medium")  # D4RL-style: the expert as it is; under Gaussian action noise
DEFAULT_NOISE = {"expert": 0.0, "medium": 0.03}  # rad, std of the medium tier's action noise
DEFAULT_SUITE = "rough"
DEFAULT_TIME_LIMIT = 420.0  # s, as bert-crawl evaluate: room for the slowest crossing
MAX_TRIES = 3  # runs of an episode slot with --only-crossed: at most 3x --episodes episodes
MAX_EPISODES = 100_000  # per dataset: the episodes are kept in memory until it is written


def default_dataset_id(suite_label: str, tier: str) -> str:
    """``bert/crawl-<suite>/<tier>-v0``; a suite file is named by its stem (characters other
    than letters, digits, ``_`` and ``-`` become ``_``)."""
    name = suite_label if suite_label in terrains.SUITES else Path(suite_label).stem
    return f"bert/crawl-{re.sub(r'[^A-Za-z0-9_-]', '_', name)}/{tier}-v0"


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the parent, which stops the pool and writes nothing."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_jobs(
    jobs: list[EpisodeJob],
    workers: int,
    follow_up: Callable[[dict[str, Any]], EpisodeJob | None],
) -> None:
    """Run ``jobs`` (in this process for ``workers`` 1, else a pool), hand each episode to
    ``follow_up`` as it arrives and run the job it returns, if any."""
    if workers == 1:
        todo = list(jobs)
        while todo:
            if (job := follow_up(collect_episode(todo.pop(0)))) is not None:
                todo.append(job)
        return
    results: queue.SimpleQueue = queue.SimpleQueue()
    # Ctrl-C while the pool spawns its workers would leave them half started (and the run
    # hanging at exit): SIGINT waits until the pool exists, then is delivered inside the try
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    pool = mp.get_context("spawn").Pool(min(workers, len(jobs)), initializer=_ignore_sigint)
    try:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        running = 0
        for job in jobs:
            pool.apply_async(
                collect_episode, (job,), callback=results.put, error_callback=results.put
            )
            running += 1
        while running:
            try:
                item = results.get(timeout=0.2)  # a short wait: Ctrl-C gets through at once
            except queue.Empty:
                continue
            running -= 1
            if isinstance(item, BaseException):
                raise item
            if (job := follow_up(item)) is not None:
                pool.apply_async(
                    collect_episode, (job,), callback=results.put, error_callback=results.put
                )
                running += 1
        pool.close()
    finally:
        pool.terminate()
        pool.join()


@dataclass(frozen=True)
class Collection:
    """What :func:`collect` wrote: the dataset's folder and counts."""

    dataset_id: str
    path: Path | None  # None: nothing crossed, no dataset
    requested: int  # episodes asked for
    kept: list[dict[str, Any]]  # the episodes written, in slot order (arrays included)
    runs: int  # episodes run (retries included)
    crossed_runs: int  # of which crossed
    missing: list[str]  # the courses of slots left without a crossing (--only-crossed)

    @property
    def steps(self) -> int:
        return sum(len(ep["actions"]) for ep in self.kept)

    @property
    def crossed(self) -> int:
        return sum(bool(ep["crossed"]) for ep in self.kept)


def collect(
    dataset_id: str | None = None,
    suite: str = DEFAULT_SUITE,
    episodes: int = 16,
    workers: int = 1,
    time_limit: float = DEFAULT_TIME_LIMIT,
    seed: int = 0,
    progress: bool = True,
    tier: str = "expert",
    action_noise: float | None = None,
    only_crossed: bool | None = None,
    env_kwargs: dict[str, Any] | None = None,
) -> Collection:
    """Collect ``episodes`` episodes of ``tier`` (``workers`` processes) over ``suite`` (a suite
    name or a JSON suite file) and write the dataset into the current Minari root.
    ``action_noise`` (rad) and ``only_crossed`` default to the tier's; ``env_kwargs`` join every
    episode's env (and the dataset's env spec, so ``recover_environment`` rebuilds it). Raises
    ``ValueError``/``FileExistsError`` on bad input before any work."""
    from minari.storage.datasets_root_dir import get_dataset_path
    from tqdm import tqdm

    if tier not in TIERS:
        raise UsageError(f"tier must be one of {', '.join(TIERS)}, got {tier!r}")
    label, entries = load_suite(suite)
    noise = check_noise("action_noise", tier, action_noise)
    only_crossed = tier == "expert" if only_crossed is None else bool(only_crossed)
    episodes = check_episodes("episodes", episodes)
    workers = check_int("workers", workers, 1)
    seed = check_int("seed", seed, 0)
    time_limit = check_positive("time_limit", time_limit)
    env_kwargs = check_collector_kwargs(check_env_kwargs(dict(env_kwargs or {})))
    dataset_id = default_dataset_id(label, tier) if dataset_id is None else dataset_id
    check_dataset_id(dataset_id)
    check_folder(minari_root(), "Minari root")  # before the episodes, not after them
    if Path(get_dataset_path(dataset_id)).exists():
        raise FileExistsError(f"dataset {dataset_id!r} already exists in {minari_root()}")
    remove_stale_temporaries(minari_root())
    env_suite: str | list[dict[str, Any]] = label if label in terrains.SUITES else entries
    jobs = [
        EpisodeJob(
            env_suite,
            time_limit,
            seed + i,
            i % len(entries),
            crossing_goal(entries[i % len(entries)]),
            noise,
            slot=i,
            env_kwargs=env_kwargs,
        )
        for i in range(episodes)
    ]
    bar = tqdm(total=episodes, unit="ep", desc="collect", disable=not progress)
    kept: dict[int, dict[str, Any]] = {}
    runs: list[dict[str, Any]] = []  # every episode run, its outcome only (no arrays)
    missing: list[str] = []

    def follow_up(ep: dict[str, Any]) -> EpisodeJob | None:
        """Keep the episode, or try its slot again on the next seed (--only-crossed)."""
        slot, tries = ep["slot"], ep["attempt"] + 1
        runs.append({k: ep[k] for k in ("slot", "attempt", "seed", "crossed", "status")})
        if ep["crossed"] or not only_crossed:
            kept[slot] = ep
        elif tries < MAX_TRIES:
            return replace(jobs[slot], seed=seed + slot + tries * episodes, attempt=tries)
        else:
            missing.append(entries[jobs[slot].terrain_index]["name"])
        bar.update()
        bar.set_postfix(crossed=sum(e["crossed"] for e in kept.values()))
        return None

    try:
        run_jobs(jobs, workers, follow_up)
    finally:
        bar.close()
    episodes_kept = [kept[slot] for slot in sorted(kept)]
    path = None
    if episodes_kept:
        path = write_dataset(
            dataset_id,
            episodes_kept,
            env_suite,
            time_limit,
            tier=tier,
            only_crossed=only_crossed,
            runs=runs,
            label=label,
            env_kwargs=env_kwargs,
        )
    crossed_runs = sum(bool(ep["crossed"]) for ep in runs)
    return Collection(
        dataset_id, path, episodes, episodes_kept, len(runs), crossed_runs, sorted(missing)
    )


def check_episodes(name: str, value: Any) -> int:
    """An episode count in [1, :data:`MAX_EPISODES`] (a larger one would only hang building its
    jobs); else UsageError naming ``name``."""
    try:
        return int(check_number(name, value, 1, MAX_EPISODES, integer=True))
    except ValueError as err:
        raise UsageError(str(err)) from None


def check_dataset_id(dataset_id: str) -> None:
    """A Minari dataset id, ``[namespace/]name-v<version>``; else ValueError saying so."""
    from minari.dataset.minari_dataset import parse_dataset_id

    if not isinstance(dataset_id, str) or re.fullmatch(r".+-v\d+", dataset_id) is None:
        raise ValueError(
            f"bad dataset id {dataset_id!r}: it must end in a version, e.g. "
            f"'{dataset_id}-v0' (the form is [namespace/]name-v<version>)"
        )
    try:
        parse_dataset_id(dataset_id)
    except Exception as err:  # minari raises assorted errors on malformed ids
        raise ValueError(f"bad dataset id {dataset_id!r}: {err}") from None


def check_noise(name: str, tier: str, value: float | None) -> float:
    """The action noise (rad) of ``tier``: its default for None; > 0 for ``medium``, 0 for
    ``expert``; else UsageError naming ``name``."""
    if value is None:
        return DEFAULT_NOISE[tier]
    if tier == "expert":
        if value != 0:
            raise UsageError(
                f"{name} is for --tier medium; the expert tier has none, got {value!r}"
            )
        return 0.0
    return check_positive(name, value)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``bert-crawl collect``."""
    parser.add_argument(
        "--env-kwargs",
        metavar="JSON",
        default=None,
        help="env arguments for every episode, stored with the dataset, e.g. "
        '\'{"randomize": "default"}\'',
    )
    parser.add_argument(
        "--suite",
        default=DEFAULT_SUITE,
        help=f"terrain suite: a name ({', '.join(terrains.SUITES)}) or a JSON file of specs "
        f"(default {DEFAULT_SUITE})",
    )
    parser.add_argument("--episodes", type=int, default=16, help="number of episodes")
    parser.add_argument(
        "--tier",
        default="expert",
        metavar="{" + ",".join(TIERS) + "}",
        help="expert (default): the expert as it is; medium: under Gaussian action noise",
    )
    parser.add_argument(
        "--action-noise",
        type=float,
        default=None,
        help=f"rad, std of the medium tier's noise on every action (default "
        f"{DEFAULT_NOISE['medium']:g})",
    )
    parser.add_argument(
        "--only-crossed",
        action=argparse.BooleanOptionalAction,
        default=None,
        help=f"keep only episodes that cross, each tried up to {MAX_TRIES} times on further "
        "seeds (default: on for expert, off for medium)",
    )
    parser.add_argument(
        "--dataset-id",
        default=None,
        help="Minari dataset id (default bert/crawl-<suite>/<tier>-v0)",
    )
    parser.add_argument("--workers", type=int, default=1, help="worker processes")
    parser.add_argument(
        "--time-limit",
        type=float,
        default=DEFAULT_TIME_LIMIT,
        help=f"s of simulated time per episode at most (default {DEFAULT_TIME_LIMIT:g})",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    parser.add_argument("--out", default=None, help="Minari root (default MINARI_DATASETS_PATH)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """Collect and write the dataset; returns the exit status (1: fewer crossings than asked)."""
    try:  # the options by their command-line names, before any work
        if args.tier not in TIERS:
            raise UsageError(f"--tier must be one of {', '.join(TIERS)}, got {args.tier!r}")
        check_noise("--action-noise", args.tier, args.action_noise)
        check_episodes("--episodes", args.episodes)
        check_int("--workers", args.workers, 1)
        check_int("--seed", args.seed, 0)
        check_positive("--time-limit", args.time_limit)
        env_kwargs = parse_env_kwargs(args.env_kwargs)
    except UsageError as err:
        sys.stderr.write(f"bert-crawl collect: error: {err}\n")
        return EXIT_USAGE
    out = os.environ.get("MINARI_DATASETS_PATH") if args.out is None else args.out
    root = contextlib.nullcontext() if out is None else _minari_root(Path(out))
    t0 = time.perf_counter()
    try:
        with root:
            result = collect(
                args.dataset_id,
                suite=args.suite,
                episodes=args.episodes,
                workers=args.workers,
                time_limit=args.time_limit,
                seed=args.seed,
                progress=not args.no_progress,
                tier=args.tier,
                action_noise=args.action_noise,
                only_crossed=args.only_crossed,
                env_kwargs=env_kwargs,
            )
    except DatasetTaken as err:  # the episodes are kept, under another name
        sys.stderr.write(f"bert-crawl collect: error: {err}\n")
        return 1
    except (ValueError, FileExistsError) as err:
        sys.stderr.write(f"bert-crawl collect: error: {err}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("bert-crawl collect: interrupted; no dataset written\n")
        return 130
    wall = time.perf_counter() - t0
    n = len(result.kept)
    print(
        f"crossed {result.crossed_runs} of {result.runs} episodes run; kept {n} "
        f"({result.crossed} crossed), {result.steps} steps"
    )
    if result.missing:
        courses = ", ".join(result.missing)
        sys.stderr.write(
            f"bert-crawl collect: only {n} of {result.requested} episodes crossed within "
            f"{MAX_TRIES} tries each (none on: {courses})"
            + ("; no dataset written\n" if result.path is None else f"; wrote the {n}\n")
        )
    if result.path is not None:
        size = sum(f.stat().st_size for f in result.path.rglob("*") if f.is_file())
        print(
            f"wrote {result.dataset_id} ({n} episodes, {size / 1e6:.1f} MB) to {result.path} "
            f"in {wall:.1f} s"
        )
    return 1 if result.missing else 0
