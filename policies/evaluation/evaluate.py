"""``bert-crawl evaluate``: a policy over a terrain suite, as a table, ``summary.json``, a report
and plots.

    bert-crawl evaluate                              # expert crosses the thesis' 5 courses
    bert-crawl evaluate --suite rough --episodes 3 --workers 4 --out runs/rough
    bert-crawl evaluate --suite my_courses.json      # a JSON list of terrain specs of your own
    bert-crawl evaluate --terrain '{"kind": "step", "height": 0.011}'   # one course
    bert-crawl evaluate --policy models/ppo.zip      # a saved stable-baselines3 model
    bert-crawl evaluate --ray auto                   # spread the episodes over a Ray cluster

For every terrain spec of the suite and every episode it builds
``gym.make(env_id, terrain=spec, time_limit=..., **env_kwargs)``, runs the policy with
:func:`policies.harness.run_episode` until the course is crossed (the trunk has travelled the
spec's goal, by default :func:`policies.evaluation.courses.crossing_goal`: the rear feet past the
last obstacle), or a fall, a controller stop, the time limit, and records the outcome. Episode
seeds derive from ``--seed``, the terrain index and the episode index (:func:`episode_seed`), so
every record in ``summary.json`` holds what it takes to replay it (:func:`replay`). Results are
appended to ``episodes.jsonl`` as they arrive and ``summary.json`` is rewritten after each one,
so an interrupted run loses nothing and ``--resume`` finishes it. The schema of ``summary.json``
is :data:`SUMMARY_SCHEMA`, documented in ``docs/evaluate.md``.

Python API: :func:`evaluate` (what the CLI calls), :func:`replay`, :func:`episode_seed`,
:func:`load_trajectory`. The parts: :mod:`~policies.evaluation.schema`,
:mod:`~policies.evaluation.records`, :mod:`~policies.evaluation.episodes`,
:mod:`~policies.evaluation.backends`, :mod:`~policies.evaluation.report`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import terrains
from policies.evaluation.backends import Runner, connect_ray, processes, ray_backend, serial
from policies.evaluation.courses import goals as course_goals
from policies.evaluation.courses import parse_terrain, resolve_suite
from policies.evaluation.episodes import replay, run_task
from policies.evaluation.records import (
    EpisodeResult,
    EpisodeTask,
    episode_seed,
    load_trajectory,
    save_trajectory,
)
from policies.evaluation.report import build_summary, format_table, write_json, write_outputs
from policies.evaluation.resume import (
    EPISODES_FILE,
    Earlier,
    check_out,
    prepare_out,
    read_earlier,
)
from policies.evaluation.schema import STATUSES, SUMMARY_SCHEMA, WALL_TIME_FIELDS
from policies.saved import resolve_policy
from policies.usage import (
    EXIT_USAGE,
    UsageError,
    check_env_kwargs,
    check_int,
    check_positive,
    parse_env_kwargs,
)

DEFAULT_SUITE = "thesis"  # the thesis' flat, uneven, rough and step cases (5 courses)
DEFAULT_EPISODES = 1  # per terrain
# s of simulated time per episode: the thesis courses' goals are 0.90-1.00 m of trunk travel, which
# the expert (3-3.5 mm/s) covers in 260-330 s; 420 s leaves room for a slower crossing and keeps
# the default run (5 courses on 2 workers) at a few minutes of wall time
DEFAULT_TIME_LIMIT = 420.0
DEFAULT_WORKERS = 2  # parallel episode processes (1: in this process)
DEFAULT_OUT = "evaluation"  # output folder

EvaluationError = UsageError  # bad input to evaluate(): the CLI prints it as one line

__all__ = [
    "STATUSES",
    "SUMMARY_SCHEMA",
    "WALL_TIME_FIELDS",
    "EvaluationError",
    "episode_seed",
    "evaluate",
    "load_trajectory",
    "replay",
]


def evaluate(
    suite: str = DEFAULT_SUITE,
    policy: str = "expert",
    episodes: int = DEFAULT_EPISODES,
    seed: int = 0,
    out: str | Path = DEFAULT_OUT,
    workers: int = DEFAULT_WORKERS,
    ray_address: str | None = None,
    time_limit: float = DEFAULT_TIME_LIMIT,
    goal: float | None = None,
    video: bool = False,
    resume: bool = False,
    progress: bool = False,
    plots: bool = True,
    max_episodes: int | None = None,
    runner: Runner = run_task,
    env_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Evaluate ``policy`` over terrain suite ``suite``; returns the ``summary.json`` document.

    ``suite``: a suite name (``terrains.SUITES``), the path of a JSON suite file, or a list of
    specs (:func:`policies.evaluation.courses.resolve_suite`). ``time_limit`` in s of simulated
    time. ``goal`` (m of trunk travel) overrides every course's own goal (its ``"goal"`` or
    :func:`~policies.evaluation.courses.crossing_goal`); None keeps them. ``workers`` 1 runs in
    this process, more use a process pool; ``ray_address`` (``"local"``, ``"auto"`` or a cluster
    address) uses Ray instead. ``resume`` keeps the episodes already in ``out/episodes.jsonl``.
    ``max_episodes`` stops after that many new episodes (the run stays incomplete, for
    ``resume``). ``env_kwargs`` are env arguments for every episode, over the policy's own
    (a saved model's sidecar; e.g. ``{"robot": {"friction": 0.2}}`` or a ``randomize``).
    ``runner`` runs one :class:`EpisodeTask` (default :func:`run_task`); it must be
    a picklable module-level function for the process and Ray backends.
    Raises :class:`EvaluationError` on bad input."""
    label, specs = resolve_suite(suite)
    goals = course_goals(specs, goal)
    episodes = check_int("episodes", episodes, 1)
    seed = check_int("seed", seed, 0)
    workers = check_int("workers", workers, 1)
    time_limit = check_positive("time_limit", time_limit)
    goal = None if goal is None else goals[0]
    if ray_address is not None:
        try:
            import ray
        except ImportError:
            raise EvaluationError(
                "--ray needs Ray: pip install 'bert-gym[ray]' (or pip install 'ray>=2.60')"
            ) from None
    spec = resolve_policy(policy)
    if env_kwargs:
        merged = {**spec.env_kwargs, **check_env_kwargs(env_kwargs)}
        spec = dataclasses.replace(spec, env_kwargs=merged)
    out = Path(out).resolve()
    check_out(out)
    if max_episodes is not None:
        max_episodes = check_int("max_episodes", max_episodes, 0)
    config = {
        "suite": label,
        "policy": spec.name,
        "env_id": spec.env_id,
        "env_kwargs": spec.env_kwargs,
        "episodes": episodes,
        "seed": seed,
        "time_limit": time_limit,
        "goal": goal,  # None: every course its own crossing goal
        "specs": specs,
    }
    # nothing in ``out`` is touched until the run can start (issue 14): read, connect, write
    earlier: Earlier | None = read_earlier(out, config, specs) if resume else None
    records: list[dict[str, Any]] = [] if earlier is None else list(earlier.records)

    done = {(r["terrain_index"], r["episode"]) for r in records}
    tasks = []
    for ti, terrain in enumerate(specs):
        for ep in range(episodes):
            if (ti, ep) in done:
                continue
            tasks.append(
                EpisodeTask(
                    terrain=terrain["name"],
                    terrain_index=ti,
                    episode=ep,
                    seed=episode_seed(seed, ti, ep),
                    env_id=spec.env_id,
                    env_kwargs={**spec.env_kwargs, "terrain": terrain, "time_limit": time_limit},
                    policy=spec,
                    goal=goals[ti],
                    keep_trajectory=ep == 0,
                    video=video and ti == 0 and ep == 0,
                    course_end=terrains.course_end(terrain),
                )
            )
    if max_episodes is not None:
        tasks = tasks[:max_episodes]
    total = len(specs) * episodes
    if ray_address is not None:
        connect_ray(ray_address, workers)  # UsageError before anything is written
    try:
        prepare_out(out, config, earlier)
    except BaseException:
        if ray_address is not None:
            import ray

            ray.shutdown()
        raise
    if ray_address is not None:
        backend, results = "ray", ray_backend(tasks, runner)
    elif workers > 1 and len(tasks) > 1:
        backend, results = "processes", processes(tasks, workers, out, runner)
    else:
        backend, results = "serial", serial(tasks, runner)

    start = time.perf_counter()
    execution = {"backend": backend, "workers": workers, "wall_time": 0.0}
    bar = _progress(total, len(records), progress)
    try:
        for result in results:
            records.append(_store(result, out))
            bar.update(1)
            bar.set_postfix_str(f"{result.record['terrain']}: {result.record['status']}")
            execution["wall_time"] = time.perf_counter() - start
            write_json(
                out / "summary.json",
                build_summary(config, specs, records, execution, complete=False),
            )
    finally:
        bar.close()
    complete = len(records) == total
    summary = build_summary(config, specs, records, execution, complete=complete)
    write_json(out / "summary.json", summary)
    if plots:
        write_outputs(summary, out)
    return summary


def _progress(total: int, initial: int, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        unit="episode",
        disable=not enabled,
        file=sys.stderr,
        desc="evaluate",
        dynamic_ncols=True,
    )


def _store(result: EpisodeResult, out: Path) -> dict[str, Any]:
    """Save a result's trajectory and video, append its record to ``episodes.jsonl``."""
    rec = dict(result.record)
    stem = f"{rec['terrain']}_ep{rec['episode']}"
    if result.trajectory is not None:
        path = out / "trajectories" / f"{stem}.npz"
        save_trajectory(result.trajectory, path)
        rec["trajectory"] = path.relative_to(out).as_posix()
    if result.video is not None:
        path = out / f"{stem}.mp4"
        path.write_bytes(result.video)
        rec["video"] = path.name
    with open(out / EPISODES_FILE, "a") as f:
        f.write(json.dumps(rec, allow_nan=False) + "\n")
        f.flush()
        os.fsync(f.fileno())
    return rec


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``bert-crawl evaluate``."""
    courses = parser.add_mutually_exclusive_group()
    courses.add_argument(
        "--suite",
        default=DEFAULT_SUITE,
        help=f"terrain suite, one of {', '.join(terrains.SUITES)} (default {DEFAULT_SUITE}), or "
        "a JSON file: a list of specs {name, kind, seed, parameters, goal (m, optional)}",
    )
    courses.add_argument(
        "--terrain",
        metavar="JSON",
        default=None,
        help='one course, a JSON spec, e.g. \'{"kind": "step", "height": 0.011}\'',
    )
    parser.add_argument(
        "--policy",
        default="expert",
        help="'expert' (the thesis controller) or a stable-baselines3 .zip with a sidecar .json",
    )
    parser.add_argument("--episodes", type=int, default=DEFAULT_EPISODES, help="per terrain")
    parser.add_argument("--seed", type=int, default=0, help="run seed (>= 0)")
    parser.add_argument("--out", default=DEFAULT_OUT, help=f"output folder ({DEFAULT_OUT})")
    parser.add_argument(
        "--workers", type=int, default=DEFAULT_WORKERS, help="parallel processes (1: serial)"
    )
    parser.add_argument(
        "--ray",
        metavar="ADDRESS",
        default=None,
        help="run on Ray: 'local' starts a local instance, 'auto' joins a running one "
        "(or starts one), else a cluster address",
    )
    parser.add_argument(
        "--time-limit",
        type=float,
        default=DEFAULT_TIME_LIMIT,
        help=f"simulated seconds per episode ({DEFAULT_TIME_LIMIT:g})",
    )
    parser.add_argument(
        "--goal",
        type=float,
        default=None,
        help="m of trunk travel that count as a success on every terrain (default: each course's "
        "crossing, its end + 0.2 m)",
    )
    parser.add_argument(
        "--env-kwargs",
        metavar="JSON",
        default=None,
        help='env arguments for every episode, e.g. \'{"robot": {"friction": 0.2}}\' or '
        '\'{"randomize": "default"}\'',
    )
    parser.add_argument("--video", action="store_true", help="save an MP4 of the first episode")
    parser.add_argument(
        "--resume", action="store_true", help="continue a partial run in the same --out"
    )


def run(args: argparse.Namespace) -> int:
    """``bert-crawl evaluate``: returns the exit status (2 on bad input)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        summary = evaluate(
            suite=args.suite if args.terrain is None else parse_terrain(args.terrain),
            policy=args.policy,
            episodes=args.episodes,
            seed=args.seed,
            out=args.out,
            workers=args.workers,
            ray_address=args.ray,
            time_limit=args.time_limit,
            goal=args.goal,
            video=args.video,
            resume=args.resume,
            progress=True,
            env_kwargs=parse_env_kwargs(args.env_kwargs),
        )
    except EvaluationError as err:
        print(f"bert-crawl evaluate: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(
            f"bert-crawl evaluate: interrupted; finished episodes are in {args.out}/"
            f"{EPISODES_FILE}, rerun with --resume",
            file=sys.stderr,
        )
        return 130
    print(format_table(summary))
    out = Path(args.out)
    print(f"\nsummary: {out / 'summary.json'}  report: {out / 'report.md'}")
    return 0 if summary["complete"] else 1
