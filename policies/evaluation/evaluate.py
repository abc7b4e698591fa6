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
appended to ``episodes.jsonl`` as they arrive and ``summary.json`` is kept current
(:mod:`~policies.evaluation.running`), so an interrupted run loses nothing and ``--resume``
finishes it. Only files an evaluation wrote are ever removed from ``--out``, and one run at a
time writes there (:mod:`~policies.evaluation.outdir`). The schema of ``summary.json`` is
:data:`SUMMARY_SCHEMA`, documented in ``docs/evaluate.md``.

Python API: :func:`evaluate` (what the CLI calls), :func:`replay`, :func:`episode_seed`,
:func:`load_trajectory`. The parts: :mod:`~policies.evaluation.schema`,
:mod:`~policies.evaluation.records`, :mod:`~policies.evaluation.episodes`,
:mod:`~policies.evaluation.backends`, :mod:`~policies.evaluation.report`.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import terrains
from policies.evaluation import outdir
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
from policies.evaluation.report import format_table, output_paths, write_outputs
from policies.evaluation.resume import (
    EPISODES_FILE,
    SUMMARY_FILE,
    Earlier,
    check_out,
    prepare_out,
    read_earlier,
)
from policies.evaluation.running import RunningSummary
from policies.evaluation.schema import FAILED_STATUSES, STATUSES, SUMMARY_SCHEMA, WALL_TIME_FIELDS
from policies.saved import (
    PARAM_HELP,
    PolicySpec,
    check_policy_env,
    expert_params,
    parse_policy_params,
    resolve_policy,
)
from policies.usage import (
    EXIT_OK,
    EXIT_USAGE,
    UsageError,
    check_env_kwargs,
    check_int,
    check_positive,
    parse_env_kwargs,
)
from policies.writable import check_folder, listing

EXIT_FAILED = 1  # the run is incomplete, or every episode of it failed

DEFAULT_SUITE = "thesis"  # the thesis' flat, uneven, rough and step cases (5 courses)
DEFAULT_EPISODES = 1  # per terrain
# s of simulated time per episode: the thesis courses' goals are 0.90-1.00 m of trunk travel, which
# the expert (3-3.5 mm/s) covers in 260-330 s; 420 s leaves room for a slower crossing and keeps
# the default run (5 courses on 2 workers) at a few minutes of wall time
DEFAULT_TIME_LIMIT = 420.0
DEFAULT_WORKERS = 2  # parallel episode processes (1: in this process)
DEFAULT_OUT = "evaluation"  # output folder
# episodes of one run at most (courses x --episodes): its task list and records stay in memory
MAX_RUN_EPISODES = 100_000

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
    overwrite: bool = False,
    env_kwargs: dict[str, Any] | None = None,
    policy_params: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Evaluate ``policy`` over terrain suite ``suite``; returns the ``summary.json`` document.

    ``suite``: a suite name (``terrains.SUITES``), the path of a JSON suite file, or a list of
    specs (:func:`policies.evaluation.courses.resolve_suite`). ``time_limit`` in s of simulated
    time. ``goal`` (m of trunk travel) overrides every course's own goal (its ``"goal"`` or
    :func:`~policies.evaluation.courses.crossing_goal`); None keeps them. ``workers`` 1 runs in
    this process, more use a process pool; ``ray_address`` (``"local"``, ``"auto"`` or a cluster
    address) uses Ray instead. ``resume`` keeps the episodes already in ``out/episodes.jsonl``;
    without it a folder that holds files is refused unless ``overwrite``, which removes only the
    files an earlier evaluation wrote (:mod:`policies.evaluation.outdir`). ``max_episodes``
    stops after that many new episodes (the run stays incomplete, for ``resume``).
    ``env_kwargs`` are env arguments for every episode, over the policy's own (a saved model's
    sidecar; e.g. ``{"robot": {"friction": 0.2}}`` or a ``randomize``). ``policy_params`` are
    the expert's :class:`~policies.crawl.policy.CrawlPolicy` keywords (``--param``; ``{"robot":
    "env"}`` tells it the env's robot, see :func:`policies.saved.expert_params`); by default it
    is the thesis' controller whatever the env. ``runner`` runs one
    :class:`EpisodeTask` (default :func:`run_task`); it must be a picklable module-level
    function for the process and Ray backends.
    Raises :class:`EvaluationError` on bad input."""
    plan = _plan(
        suite,
        policy,
        episodes,
        seed,
        workers,
        ray_address,
        time_limit,
        goal,
        env_kwargs,
        policy_params,
    )
    out = Path(out).resolve()
    check_out(out)
    if max_episodes is not None:
        max_episodes = check_int("max_episodes", max_episodes, 0)
    with _open_out(out, plan, ray_address, workers, resume, overwrite) as earlier:
        tasks = _tasks(plan, earlier, video)[:max_episodes]
        backend, results = _backend(tasks, workers, ray_address, out, runner)
        return _collect(plan, earlier, backend, workers, results, out, progress, plots)


@dataclasses.dataclass(frozen=True)
class _Plan:
    """A checked run: its ``run.json`` configuration, courses, goals and policy."""

    config: dict[str, Any]
    specs: list[dict[str, Any]]
    goals: list[float]
    policy: PolicySpec

    @property
    def total(self) -> int:
        return len(self.specs) * self.config["episodes"]


def _plan(
    suite: str | list[dict[str, Any]],
    policy: str,
    episodes: int,
    seed: int,
    workers: int,
    ray_address: str | None,
    time_limit: float,
    goal: float | None,
    env_kwargs: dict[str, Any] | None = None,
    policy_params: dict[str, Any] | None = None,
) -> _Plan:
    """Check the arguments, the policy and its env (before anything is touched)."""
    label, specs = resolve_suite(suite)
    goals = course_goals(specs, goal)
    episodes = check_int("episodes", episodes, 1)
    if episodes * len(specs) > MAX_RUN_EPISODES:
        raise EvaluationError(
            f"episodes x courses must be at most {MAX_RUN_EPISODES}, got {episodes} x "
            f"{len(specs)}; split the suite into several runs"
        )
    seed = check_int("seed", seed, 0)
    check_int("workers", workers, 1)
    time_limit = check_positive("time_limit", time_limit)
    if ray_address is not None:
        try:
            import ray  # noqa: F401
        except ImportError:
            raise EvaluationError(
                "--ray needs Ray: pip install 'bert-gym[ray]' (or pip install 'ray>=2.60')"
            ) from None
    spec = resolve_policy(policy)
    if env_kwargs:
        merged = {**spec.env_kwargs, **check_env_kwargs(env_kwargs)}
        spec = dataclasses.replace(spec, env_kwargs=merged)
    params = expert_params(spec, policy_params or {}, spec.env_kwargs)
    spec = dataclasses.replace(spec, params=params)
    check_policy_env(spec, specs[0], time_limit)  # a mismatch is one line, not N errors
    told = {"policy_params": params} if params else {}  # run.json as before without --param
    config = {
        "suite": label,
        "policy": spec.name,
        **told,
        "env_id": spec.env_id,
        "env_kwargs": spec.env_kwargs,
        "episodes": episodes,
        "seed": seed,
        "time_limit": time_limit,
        "goal": None if goal is None else goals[0],  # None: every course its own crossing goal
        "specs": specs,
    }
    return _Plan(config, specs, goals, spec)


@contextlib.contextmanager
def _open_out(
    out: Path, plan: _Plan, ray_address: str | None, workers: int, resume: bool, overwrite: bool
) -> Iterator[Earlier | None]:
    """Connect to Ray, lock ``out``, read an earlier run (``resume``) or refuse a folder that
    holds files (unless ``overwrite``), then make it ready; yields what ``resume`` keeps.
    Nothing in ``out`` is changed until every check has passed (issue 14)."""
    if ray_address is not None:
        connect_ray(ray_address, workers)  # UsageError before anything is written
    try:
        check_folder(out, "output folder")
        with outdir.locked(out):
            earlier = read_earlier(out, plan.config, plan.specs) if resume else None
            if earlier is None:
                outdir.check_fresh(out, overwrite)
                kept = outdir.clear_earlier(out)
                if kept:
                    print(
                        f"bert-crawl evaluate: kept {len(kept)} files in {out} that it did not "
                        f"write: {listing(kept)}",
                        file=sys.stderr,
                    )
            prepare_out(out, plan.config, earlier)
            yield earlier
    finally:
        if ray_address is not None:
            import ray

            ray.shutdown()


def _tasks(plan: _Plan, earlier: Earlier | None, video: bool) -> list[EpisodeTask]:
    """The episodes still to run, in (terrain, episode) order."""
    done = (
        set() if earlier is None else {(r["terrain_index"], r["episode"]) for r in earlier.records}
    )
    spec, config = plan.policy, plan.config
    tasks = []
    for ti, terrain in enumerate(plan.specs):
        kwargs = {**spec.env_kwargs, "terrain": terrain, "time_limit": config["time_limit"]}
        for ep in range(config["episodes"]):
            if (ti, ep) in done:
                continue
            tasks.append(
                EpisodeTask(
                    terrain=terrain["name"],
                    terrain_index=ti,
                    episode=ep,
                    seed=episode_seed(config["seed"], ti, ep),
                    env_id=spec.env_id,
                    env_kwargs=kwargs,
                    policy=spec,
                    goal=plan.goals[ti],
                    keep_trajectory=ep == 0,
                    video=video and ti == 0 and ep == 0,
                    course_end=terrains.course_end(terrain),
                )
            )
    return tasks


def _backend(
    tasks: list[EpisodeTask], workers: int, ray_address: str | None, out: Path, runner: Runner
) -> tuple[str, Iterator[EpisodeResult]]:
    """The backend's name and its results as they arrive."""
    if ray_address is not None:
        return "ray", ray_backend(tasks, runner)
    if workers > 1 and len(tasks) > 1:
        return "processes", processes(tasks, workers, out, runner)
    return "serial", serial(tasks, runner)


def _collect(
    plan: _Plan,
    earlier: Earlier | None,
    backend: str,
    workers: int,
    results: Iterator[EpisodeResult],
    out: Path,
    progress: bool,
    plots: bool,
) -> dict[str, Any]:
    """Store the results as they arrive, keep ``summary.json`` current; the final summary."""
    running = RunningSummary(plan.config, plan.specs, [] if earlier is None else earlier.records)
    start = time.perf_counter()
    execution = {"backend": backend, "workers": workers, "wall_time": 0.0}
    bar = _progress(plan.total, len(running), progress)
    try:
        for result in results:
            running.add(_store(result, out))
            bar.update(1)
            bar.set_postfix_str(f"{result.record['terrain']}: {result.record['status']}")
            execution["wall_time"] = time.perf_counter() - start
            running.write_interim(out / SUMMARY_FILE, execution)
    finally:
        bar.close()
    summary = running.document(execution, complete=len(running) == plan.total)
    running.write(out / SUMMARY_FILE, execution, summary["complete"])
    if plots:
        outdir.record(out, *output_paths(summary, out))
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
        outdir.record(out, path)
        save_trajectory(result.trajectory, path)
        rec["trajectory"] = path.relative_to(out).as_posix()
    if result.video is not None:
        path = out / f"{stem}.mp4"
        outdir.record(out, path)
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
    parser.add_argument(
        "--param", metavar="KEY=VALUE", action="append", default=None, help=PARAM_HELP
    )
    parser.add_argument("--video", action="store_true", help="save an MP4 of the first episode")
    folder = parser.add_mutually_exclusive_group()
    folder.add_argument(
        "--resume", action="store_true", help="continue a partial run in the same --out"
    )
    folder.add_argument(
        "--overwrite",
        action="store_true",
        help="write into an --out that holds files: remove an earlier evaluation's files "
        "(those in its manifest.txt) and keep everything else",
    )


def check_options(args: argparse.Namespace) -> None:
    """The numeric options by their command-line names (``--seed must be ...``), before any
    work; :class:`EvaluationError` otherwise."""
    check_int("--episodes", args.episodes, 1)
    check_int("--seed", args.seed, 0)
    check_int("--workers", args.workers, 1)
    check_positive("--time-limit", args.time_limit)
    course_goals([], args.goal, "--goal")  # > 0 and on the map


def run(args: argparse.Namespace) -> int:
    """``bert-crawl evaluate``: returns the exit status (2 on bad input; 1 for a run left
    incomplete or one whose every episode failed)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        check_options(args)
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
            overwrite=args.overwrite,
            env_kwargs=parse_env_kwargs(args.env_kwargs),
            policy_params=parse_policy_params(args.param),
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
    print(f"\nsummary: {out / SUMMARY_FILE}  report: {out / 'report.md'}")
    failed = [e for e in summary["episodes"] if e["status"] in FAILED_STATUSES]
    if failed and len(failed) == len(summary["episodes"]):
        first = failed[0]
        print(
            f"bert-crawl evaluate: error: every episode failed; the first, {first['terrain']} "
            f"episode {first['episode']}: {first['status']}, {first['reason']}",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return EXIT_OK if summary["complete"] else EXIT_FAILED
