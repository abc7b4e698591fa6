"""The end-of-training check of ``bert-crawl train``: the policy and the expert on held-out suite
entries, counted as ``bert-crawl evaluate`` counts crossings, as rows, a summary and a table."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from bert_gym.env import DEFAULT_CONTROL_FREQUENCY

EVAL_FRACTION = 0.25  # the final evaluation simulates at most this fraction of the training


def eval_entries(requested: int | None, available: int, timesteps: int, time_limit: float) -> int:
    """How many suite entries the final evaluation runs: ``requested`` (clamped to the suite),
    or by default as many as keep its simulated time (expert and policy, ``time_limit`` s each
    per entry) within :data:`EVAL_FRACTION` of the training's (``timesteps`` at 50 Hz), at
    least one."""
    if requested is not None:
        return min(max(0, requested), available)
    budget = EVAL_FRACTION * timesteps / DEFAULT_CONTROL_FREQUENCY
    return min(available, max(1, int(budget // (2.0 * time_limit))))


def evaluate_on_suite(
    policy: Any,
    env_id: str,
    env_kwargs: dict[str, Any],
    entries: list[dict[str, Any]],
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Run ``policy`` (an SB3 model, or None for the expert on plain BertCrawl-v0) once on each
    suite entry with :func:`policies.harness.run_episode`, until the entry's course is crossed
    or the episode ends; one row per entry. A quick check for the end of training with the
    evaluation's one definition of success (:func:`policies.evaluation.records.classify`): the
    course crossed (:func:`~policies.evaluation.courses.crossing_goal` m of trunk travel) within
    ``env_kwargs["time_limit"]``, without a fall or a controller stop."""
    import bert_gym  # noqa: F401
    from policies.crawl.policy import CrawlPolicy
    from policies.evaluation.courses import crossing_goal
    from policies.evaluation.episodes import stop_condition
    from policies.evaluation.records import classify
    from policies.harness import run_episode

    rows = []
    for entry in entries:
        goal = crossing_goal(entry)
        actor = CrawlPolicy() if policy is None else policy
        env = gym.make(env_id, terrain=entry, **env_kwargs)
        try:
            traj = run_episode(env, actor, seed=seed, until=stop_condition(actor, goal))
        finally:
            env.close()
        margins = traj.margins
        rows.append(
            {
                "terrain": entry["name"],
                "goal_m": goal,
                "success": classify(traj, goal)[0] == "success",
                "fell": bool(traj.terminated),
                "distance_m": traj.distance,
                "speed_mm_s": 1e3 * traj.speed,
                "min_sm_mm": 1e3 * float(margins.min()) if margins.size else float("nan"),
                "median_sm_mm": 1e3 * float(np.median(margins)) if margins.size else float("nan"),
                "liftoffs": int(margins.size),
            }
        )
    return rows


def summarise(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Suite-level columns: success rate (courses crossed, as ``bert-crawl evaluate`` counts
    them), mean distance (m) and speed (mm/s), min and median stability margin at lift-off over
    all entries (mm), falls."""

    def finite(key: str) -> np.ndarray:
        v = np.array([r[key] for r in rows], dtype=float)
        return v[np.isfinite(v)]

    mins, meds = finite("min_sm_mm"), finite("median_sm_mm")
    return {
        "episodes": len(rows),
        "success": float(np.mean([r["success"] for r in rows])),
        "distance_m": float(np.mean([r["distance_m"] for r in rows])),
        "speed_mm_s": float(np.mean([r["speed_mm_s"] for r in rows])),
        "min_sm_mm": float(mins.min()) if mins.size else float("nan"),
        "median_sm_mm": float(np.median(meds)) if meds.size else float("nan"),
        "falls": int(sum(r["fell"] for r in rows)),
    }


def markdown_table(summaries: dict[str, dict[str, float]]) -> str:
    """A markdown table of :func:`summarise` results, one row per policy."""
    head = (
        "| policy | episodes | crossed | distance (m) | speed (mm/s) | min SM (mm) "
        "| median SM (mm) | falls |"
    )
    lines = [head, "|" + "---|" * 8]
    for name, s in summaries.items():
        lines.append(
            f"| {name} | {s['episodes']} | {s['success']:.2f} | {s['distance_m']:.4f} | "
            f"{s['speed_mm_s']:.2f} | {s['min_sm_mm']:.1f} | {s['median_sm_mm']:.1f} | "
            f"{s['falls']} |"
        )
    return "\n".join(lines) + "\n"
