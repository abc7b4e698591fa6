"""Figures of an episode like the thesis' Figs. 5.4-5.6, and a bar chart across terrains.

    from policies.evaluation import plots
    plots.plot_task_coordinates(traj, "task.png")     # x_b, z_b, roll, pitch, d_i over time
    plots.plot_joint_angles(traj, "joints.png")       # q and theta per leg over time
    plots.plot_margins(traj, "margins.png")           # true SM at every lift-off

``traj`` is a :class:`policies.harness.Trajectory`. Every function draws on its own
:class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot, no global state), writes a PNG
to ``path`` and returns the figure, so that notebooks can show it as well.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from bert_gym import robot
from policies.harness import Trajectory

DPI = 110  # dots per inch of the PNGs
SM_THRESHOLD = 0.03  # m, the thesis' SM_threshold (§4.4.4), drawn as a reference line
LEG_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")  # Fr, Fl, Rl, Rr
_M2MM = 1e3
_RAD2DEG = 180.0 / math.pi


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | Path | None) -> Figure:
    if path is not None:
        fig.savefig(path)
    return fig


def plot_task_coordinates(
    traj: Trajectory, path: str | Path | None = None, title: str | None = None
) -> Figure:
    """Trunk task coordinates over time (thesis Fig. 5.4): x_b and z_b (mm), roll and pitch
    (deg), measured from the sensors (solid) and desired by the controller (dashed, expert
    only: ``traj.task_des``, in the observation's convention), the leg coordinates d1..d4 (mm),
    and the true forward distance (mm) with the lift-offs as vertical lines coloured by leg."""
    fig = _figure(9.0, 7.0)
    axes = fig.subplots(3, 2, sharex=True)
    t = traj.time
    task = traj.task
    des = getattr(traj, "task_des", np.empty((0,)))  # desired, in the observation's convention
    has_des = des.ndim == 2 and des.shape[0] == t.size and np.isfinite(des).any()
    panels = [
        (axes[0, 0], 0, "x_b [mm]", _M2MM),
        (axes[0, 1], 1, "z_b [mm]", _M2MM),
        (axes[1, 0], 2, "roll φ [deg]", _RAD2DEG),
        (axes[1, 1], 3, "pitch ϑ [deg]", _RAD2DEG),
    ]
    for ax, i, label, scale in panels:
        if task.size:
            ax.plot(t, task[:, i] * scale, color="tab:blue", lw=1.0, label="measured")
        if has_des:
            ax.plot(t, des[:, i] * scale, color="tab:red", lw=1.0, ls="--", label="desired")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    ax = axes[2, 0]
    names = robot.LEG_NAMES
    for i in range(robot.N_LEGS):  # eq. 2.1: d_i is the side from foot i to foot i + 1
        side = f"d{i + 1} {names[i]}-{names[(i + 1) % robot.N_LEGS]}"
        if task.size:
            ax.plot(t, task[:, 4 + i] * _M2MM, color=LEG_COLORS[i], lw=1.0, label=side)
    ax.set_ylabel("side lengths d_i [mm]")
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8, ncol=2)
    ax = axes[2, 1]
    if traj.trunk_position.size:
        x = (traj.trunk_position[:, 0] - traj.trunk_position[0, 0]) * _M2MM
        ax.plot(t, x, color="black", lw=1.0, label="trunk x (true)")
    for lo in traj.liftoffs:
        ax.axvline(lo["time"], color=LEG_COLORS[lo["leg"]], lw=0.6, alpha=0.6)
    ax.set_ylabel("distance [mm]")
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8, title="lines: lift-offs", title_fontsize=7)
    fig.suptitle(title or "Trunk task coordinates")
    return _save(fig, path)


def plot_joint_angles(
    traj: Trajectory, path: str | Path | None = None, title: str | None = None
) -> Figure:
    """Joint angles q1, q2 (solid) and motor angles θ1, θ2 (dashed) per leg over time, deg
    (thesis Fig. 5.5); their difference is the spring deflection."""
    fig = _figure(9.0, 6.0)
    axes = fig.subplots(2, 2, sharex=True).ravel()
    t = traj.time
    for leg, name in enumerate(robot.LEG_NAMES):
        ax = axes[leg]
        for j, color in ((0, "tab:blue"), (1, "tab:orange")):
            col = 2 * leg + j
            if traj.joint_angles.size:
                ax.plot(
                    t, traj.joint_angles[:, col] * _RAD2DEG, color=color, lw=1.0, label=f"q{j + 1}"
                )
                ax.plot(
                    t,
                    traj.motor_angles[:, col] * _RAD2DEG,
                    color=color,
                    lw=0.8,
                    ls="--",
                    label=f"θ{j + 1}",
                )
        ax.set_title(f"leg {name}", fontsize=10)
        ax.set_ylabel("angle [deg]")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8, ncol=2)
    for ax in axes[2:]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or "Joint (q) and motor (θ) angles")
    return _save(fig, path)


def plot_margins(
    traj: Trajectory,
    path: str | Path | None = None,
    title: str | None = None,
    threshold: float = SM_THRESHOLD,
) -> Figure:
    """True stability margin at each lift-off (mm, thesis Fig. 5.6), coloured by the lifted
    leg, the planned margin (expert) as open circles and the SM threshold as a line."""
    fig = _figure(8.0, 3.6)
    ax = fig.subplots()
    legs_shown = set()
    for k, lo in enumerate(traj.liftoffs):
        leg = lo["leg"]
        label = f"true, {robot.LEG_NAMES[leg]}" if leg not in legs_shown else None
        legs_shown.add(leg)
        ax.bar(k + 1, lo["margin"] * _M2MM, color=LEG_COLORS[leg], width=0.7, label=label)
    planned = [(k + 1, lo["planned"]) for k, lo in enumerate(traj.liftoffs)]
    planned = [(k, p) for k, p in planned if p is not None and math.isfinite(p)]
    if planned:
        ks, ps = zip(*planned, strict=True)
        ax.plot(ks, np.array(ps) * _M2MM, "o", mfc="none", mec="black", label="planned")
    ax.axhline(
        threshold * _M2MM,
        color="gray",
        ls="--",
        lw=1.0,
        label=f"threshold {threshold * _M2MM:.0f} mm",
    )
    ax.axhline(0.0, color="black", lw=0.6)
    values = [lo["margin"] * _M2MM for lo in traj.liftoffs] + [threshold * _M2MM]
    ax.set_ylim(min(0.0, *values) * 1.2, max(values) * 1.45)
    if not traj.liftoffs:
        ax.text(0.5, 0.5, "no lift-off", transform=ax.transAxes, ha="center", va="center")
    else:
        n = len(traj.liftoffs)  # a label every lift-off up to 25, then every 5th, 10th, ...
        ax.set_xticks(np.arange(1, n + 1, 1 if n <= 25 else 5 * math.ceil(n / 125)))
    ax.set_xlabel("lift-off number")
    ax.set_ylabel("stability margin [mm]")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(loc="upper center", fontsize=8, ncol=6)
    fig.suptitle(title or "Stability margin at lift-off")
    return _save(fig, path)


def plot_terrain_bars(summary: dict[str, Any], path: str | Path | None = None) -> Figure:
    """Bar chart across the terrains of a ``summary.json``: crossed (success rate, %), mean
    distance (mm) against each course's goal, minimum true SM at lift-off (mm) and mean speed
    (mm/s)."""
    terrains = summary["terrains"]
    names = [t["name"] for t in terrains]
    x = np.arange(len(names))
    fig = _figure(max(7.0, 1.3 * len(names) + 3.0), 6.5)
    axes = fig.subplots(2, 2, sharex=True).ravel()
    goals = np.array([t["goal"] * _M2MM for t in terrains])

    def values(key: str, scale: float) -> np.ndarray:
        return np.array([np.nan if t[key] is None else t[key] * scale for t in terrains])

    panels = [
        ("success_rate", 100.0, "crossed [%]", "tab:green", None),
        ("distance_mean", _M2MM, "distance [mm]", "tab:blue", goals),
        ("sm_min", _M2MM, "min SM at lift-off [mm]", "tab:purple", SM_THRESHOLD * _M2MM),
        ("speed_mean", _M2MM, "speed [mm/s]", "tab:orange", None),
    ]
    for ax, (key, scale, label, color, ref) in zip(axes, panels, strict=True):
        v = values(key, scale)
        bars = ax.bar(x, np.nan_to_num(v), color=color, width=0.6)
        ax.bar_label(bars, labels=["-" if np.isnan(b) else f"{b:.3g}" for b in v], fontsize=8)
        highest = 0.0 if ref is None else float(np.max(ref))
        top = max([float(np.nanmax(v)) if np.isfinite(v).any() else 0.0, highest, 1e-9])
        ax.set_ylim(0.0, 100.0 * 1.15 if key == "success_rate" else top * 1.25)
        if key == "distance_mean":  # each course's own goal, a dash across its bar
            ax.hlines(ref, x - 0.4, x + 0.4, color="black", ls="--", lw=1.2, label="goal")
            ax.legend(loc="lower right", fontsize=8)
        elif ref is not None:
            ax.axhline(ref, color="gray", ls="--", lw=1.0, label=f"SM threshold {ref:.0f} mm")
            ax.legend(loc="lower right", fontsize=8)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, axis="y")
    for ax in axes[2:]:
        ax.set_xticks(x, names, rotation=25, ha="right", fontsize=8)
    cfg = summary["config"]
    fig.suptitle(
        f"{cfg['policy'] if cfg['policy'] == 'expert' else Path(cfg['policy']).name}"
        f" on suite {cfg['suite']}"
    )
    return _save(fig, path)
