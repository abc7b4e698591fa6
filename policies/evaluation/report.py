"""Aggregate episode records into ``summary.json``, the per-terrain table, ``report.md`` and the
plots."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

import terrains
from policies.evaluation.courses import CROSSING_MARGIN, HALF_BODY, TRUNK_START_X
from policies.evaluation.courses import goals as course_goals
from policies.evaluation.records import load_trajectory
from policies.evaluation.schema import FAILED_STATUSES, SCHEMA_VERSION

_RAD2DEG = 180.0 / math.pi


def _mean(values: list[float | None]) -> float | None:
    xs = [v for v in values if v is not None]
    return float(np.mean(xs)) if xs else None


def terrain_summary(
    index: int, spec: dict[str, Any], episodes: list[dict], goal: float
) -> dict[str, Any]:
    """Aggregate one terrain's episode records (units m, m/s, rad, s); ``goal`` m of trunk
    travel, ``successes`` the episodes that crossed."""
    failed = [e for e in episodes if e["status"] in FAILED_STATUSES]
    ran = [e for e in episodes if e["status"] not in FAILED_STATUSES]  # means over valid episodes
    margins = [m for e in ran for m in e["margins"]]
    stop_errors: dict[str, int] = {}
    for e in episodes:
        if e["stop"]:
            label = f"{e['error_code']} {e['error_name']}"
            stop_errors[label] = stop_errors.get(label, 0) + 1
    mins = [e["sm_min"] for e in ran if e["sm_min"] is not None]
    others = [e["other_sm_min"] for e in ran if e.get("other_sm_min") is not None]
    return {
        "name": spec["name"],
        "index": index,
        "spec": spec,
        "goal": goal,
        "course_end": terrains.course_end(spec),
        "episodes": len(episodes),
        "successes": sum(e["success"] for e in episodes),
        "success_rate": (sum(e["success"] for e in episodes) / len(episodes)) if episodes else None,
        "distance_mean": _mean([e["distance"] for e in ran]),
        "speed_mean": _mean([e["speed"] for e in ran]),
        "sm_min": min(mins) if mins else None,
        "sm_median": float(np.median(margins)) if margins else None,
        "other_losses": sum(e.get("other_losses", 0) for e in ran),
        "other_sm_min": min(others) if others else None,
        "shank_contacts": sum(e.get("shank_contacts", 0) for e in ran),
        "falls": sum(e["fall"] for e in episodes),
        "stops": sum(e["stop"] for e in episodes),
        "stop_errors": stop_errors,
        "failures": len(failed),
        "spring_deflection_mean": _mean([e["spring_deflection_mean"] for e in ran]),
        "wall_time_mean": _mean([e["wall_time"] for e in ran]),
        "real_time_factor_mean": _mean([e["real_time_factor"] for e in ran]),
    }


def build_summary(
    config: dict[str, Any],
    specs: list[dict[str, Any]],
    records: list[dict[str, Any]],
    execution: dict[str, Any],
    complete: bool,
) -> dict[str, Any]:
    """The ``summary.json`` document (validates against :data:`SUMMARY_SCHEMA`)."""
    records = sorted(records, key=lambda r: (r["terrain_index"], r["episode"]))
    goals = course_goals(specs, config["goal"])
    terrains_ = [
        terrain_summary(i, spec, [r for r in records if r["terrain_index"] == i], goal)
        for i, (spec, goal) in enumerate(zip(specs, goals, strict=True))
    ]
    return {
        "schema_version": SCHEMA_VERSION,
        "config": config,
        "execution": execution,
        "complete": complete,
        "terrains": terrains_,
        "episodes": records,
    }


def write_json(path: Path, data: Any) -> None:
    """Write atomically (a reader never sees half a file)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, allow_nan=False))
    os.replace(tmp, path)


def _fmt(value: float | None, scale: float = 1.0, digits: int = 1) -> str:
    return "-" if value is None else f"{value * scale:.{digits}f}"


TABLE_COLUMNS = (
    "terrain",
    "course end [m]",
    "goal [m]",
    "crossed",
    "dist [m]",
    "speed [mm/s]",
    "SM min [mm]",
    "SM med [mm]",
    "other losses (SM min [mm])",
    "shank contacts",
    "falls",
    "stops (error)",
    "failed",
    "defl [deg]",
    "wall [s]",
    "RTF",
)


def _other_losses(terrain: dict[str, Any]) -> str:
    """``n`` or ``n (SM min)``: the expert's losses of contact that were not its step's lift-off
    (``Trajectory.unplanned_contact_losses``), left out of the SM columns."""
    n = terrain.get("other_losses", 0)
    return f"{n} ({_fmt(terrain['other_sm_min'], 1e3, 1)})" if n else "0"


def table_rows(summary: dict[str, Any]) -> list[list[str]]:
    """One row of strings per terrain, in :data:`TABLE_COLUMNS` order."""
    rows = []
    for t in summary["terrains"]:
        stops = str(t["stops"])
        if t["stop_errors"]:
            stops += " (" + ", ".join(f"{k}: {n}" for k, n in t["stop_errors"].items()) + ")"
        rows.append(
            [
                t["name"],
                _fmt(t["course_end"], 1.0, 2),
                _fmt(t["goal"], 1.0, 2),
                f"{t['successes']}/{t['episodes']}",
                _fmt(t["distance_mean"], 1.0, 3),
                _fmt(t["speed_mean"], 1e3, 2),
                _fmt(t["sm_min"], 1e3, 1),
                _fmt(t["sm_median"], 1e3, 1),
                _other_losses(t),
                str(t.get("shank_contacts", 0)),
                str(t["falls"]),
                stops,
                str(t["failures"]),
                _fmt(t["spring_deflection_mean"], _RAD2DEG, 1),
                _fmt(t["wall_time_mean"], 1.0, 1),
                _fmt(t["real_time_factor_mean"], 1.0, 1),
            ]
        )
    return rows


def format_table(summary: dict[str, Any], markdown: bool = False) -> str:
    """The per-terrain table as aligned text (or a Markdown table)."""
    rows = [list(TABLE_COLUMNS), *table_rows(summary)]
    if markdown:
        lines = ["| " + " | ".join(r) + " |" for r in rows]
        lines.insert(1, "|" + "|".join("---" for _ in TABLE_COLUMNS) + "|")
        return "\n".join(lines)
    widths = [max(len(r[i]) for r in rows) for i in range(len(TABLE_COLUMNS))]
    lines = [
        "  ".join(
            c.ljust(w) if i == 0 else c.rjust(w)
            for i, (c, w) in enumerate(zip(r, widths, strict=True))
        )
        for r in rows
    ]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


PLOT_KINDS = ("margins", "task", "joints")  # plots/<terrain>_<kind>.png per course


def _plotted(summary: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """``(terrain name, record)`` of each course whose episode kept a trajectory."""
    plotted = []
    for t in summary["terrains"]:
        rec = next(
            (e for e in summary["episodes"] if e["terrain"] == t["name"] and e["trajectory"]),
            None,
        )
        if rec is not None:
            plotted.append((t["name"], rec))
    return plotted


def output_paths(summary: dict[str, Any], out: Path) -> list[Path]:
    """The files :func:`write_outputs` writes for ``summary`` (the plots, then ``report.md``)."""
    plot_dir = out / "plots"
    paths = [
        plot_dir / f"{name}_{kind}.png" for name, _ in _plotted(summary) for kind in PLOT_KINDS
    ]
    return [*paths, plot_dir / "terrains.png", out / "report.md"]


def write_outputs(summary: dict[str, Any], out: Path) -> list[Path]:
    """PNG plots and ``report.md`` from ``summary`` and the saved trajectories; their paths
    (:func:`output_paths`)."""
    from policies.evaluation import plots

    figures = {
        "margins": plots.plot_margins,
        "task": plots.plot_task_coordinates,
        "joints": plots.plot_joint_angles,
    }
    plot_dir = out / "plots"
    plot_dir.mkdir(exist_ok=True)
    sections = []
    for name, rec in _plotted(summary):
        traj = load_trajectory(out / rec["trajectory"])
        title = f"{name} (episode {rec['episode']}, seed {rec['seed']})"
        made = [plot_dir / f"{name}_{kind}.png" for kind in PLOT_KINDS]
        for kind, path in zip(PLOT_KINDS, made, strict=True):
            figures[kind](traj, path, title=title)
        sections.append((name, rec, made))
    bars = plot_dir / "terrains.png"
    plots.plot_terrain_bars(summary, bars)
    report = out / "report.md"
    report.write_text("\n".join(report_lines(summary, out, bars, sections)))
    return output_paths(summary, out)


def _config_line(summary: dict[str, Any]) -> str:
    """The report's first paragraph: what ran, how, and whether it finished."""
    cfg, execution = summary["config"], summary["execution"]
    goal = (
        "goal: each course crossed. "
        if cfg["goal"] is None
        else f"goal {cfg['goal']:g} m of trunk travel on every terrain. "
    )
    return (
        f"Policy `{cfg['policy']}` on `{cfg['env_id']}`, suite `{cfg['suite']}`, "
        f"{cfg['episodes']} episode(s) per terrain, seed {cfg['seed']}, time limit "
        f"{cfg['time_limit']:g} s, "
        + goal
        + f"Backend {execution['backend']} with {execution['workers']} "
        f"worker(s), {execution['wall_time']:.1f} s wall time"
        + ("." if summary["complete"] else " (**incomplete run**: use `--resume`).")
    )


_LEGEND = (
    "course end: world x where the obstacles end. goal: trunk travel along +x that crosses "
    f"the course (course end + {HALF_BODY:g} m to the rear shoulders + {CROSSING_MARGIN:g} m, "
    f"so the rear feet are past the last obstacle; the trunk starts at x = {TRUNK_START_X:g})."
    " crossed: the goal reached within "
    "the time limit without a fall or a controller stop. SM: the true stability margin at "
    "lift-off (thesis Def. 4.3). defl: mean |motor - joint angle| (spring deflection). "
    "RTF: simulated / wall time."
)


def report_lines(
    summary: dict[str, Any],
    out: Path,
    bars: Path,
    sections: list[tuple[str, dict[str, Any], list[Path]]],
) -> list[str]:
    """The lines of ``report.md``: the run, the table, the failures, each course's plots."""
    lines = [
        "# bert-crawl evaluate",
        "",
        _config_line(summary),
        "",
        _LEGEND,
        "",
        format_table(summary, markdown=True),
        "",
        f"![across terrains]({bars.relative_to(out).as_posix()})",
        "",
    ]
    failed = [e for e in summary["episodes"] if e["status"] != "success"]
    if failed:
        lines += ["## Episodes that did not cross", ""]
        lines += [
            f"- `{e['terrain']}` episode {e['episode']} (seed {e['seed']}): "
            f"**{e['status']}**, {e['reason']}"
            for e in failed
        ]
        lines.append("")
    for name, rec, made in sections:
        lines += [
            f"## {name}",
            "",
            f"Episode {rec['episode']}, seed {rec['seed']}: {rec['status']}, {rec['reason']}.",
            "",
        ]
        lines += [f"![{p.stem}]({p.relative_to(out).as_posix()})" for p in made]
        lines.append("")
    videos = [e["video"] for e in summary["episodes"] if e["video"]]
    if videos:
        lines += ["## Video", "", *[f"[{v}]({v})" for v in videos], ""]
    return lines
