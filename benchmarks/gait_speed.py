"""Benchmark: the crawl gait's steady speed against its stability margin, over its settings.

    python benchmarks/gait_speed.py [--grid small|full] [--t0 20 --t1 60] [--json rows.json]
    python benchmarks/gait_speed.py --from-json rows.json   # re-plot measured rows

Each setting is a dict of :class:`policies.crawl.params.GaitParams` overrides, walked by
``CrawlPolicy(**overrides)`` on flat ground (``BertCrawl-v0``, default seed 0). Measured per
walk:

* ``speed``: the steady forward speed (m/s) over whole gait cycles between ``t0`` and ``t1`` s
  of simulated time (:func:`steady_speed`; Init and the first steps lie before ``t0``);
* ``min_sm`` / ``median_sm``: the true stability margin (thesis Def. 4.3) at every lift-off of
  the walk (m), as :func:`policies.harness.run_episode` records it (the stepping foot leaving
  in Move CoG, Unload or Step: with ``unload_overlap`` it may leave before Move CoG ends);
* ``other_losses`` / ``other_min_sm``: the other contact losses with three feet down (a landed
  foot bouncing off the ground, a foot slipping off an edge; ``unplanned_contact_losses``) and
  the least margin at them (m);
* ``swing_min_sm``: the least true margin over every control step of the swings (Step) with
  exactly three feet down (m): what the CoG's ringing leaves after lift-off;
* ``step_period``: the mean time between lift-offs after ``t0`` (s, one leg step);
* ``error``, ``fell``: the controller's error code and whether the episode terminated.

The picture plots speed against min SM, one point per setting, like ``docs/img/workspace.png``
(the chosen settings marked). ``docs/gait-speed.md`` holds the table and the picture.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering unless the user chose a backend

import gymnasium as gym
import numpy as np

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from policies.crawl.fsm import Phase
from policies.crawl.policy import CrawlPolicy
from policies.harness import run_episode, touching

T0: float = 20.0  # s, start of the steady window
T1: float = 60.0  # s, end of the steady window (and of the walk)


def measure(
    overrides: dict[str, Any],
    t0: float = T0,
    t1: float = T1,
    seed: int = 0,
    command: float = 0.01,
    robot: Any = None,
) -> dict[str, Any]:
    """Walk ``CrawlPolicy(**overrides)`` for ``t1`` s on flat ground and measure it; with
    ``robot`` (what ``robot=`` takes) the env is that robot and the controller is told it.

    ``command`` (m/s) is the env's ``command_velocity``; the sweep holds the settings fixed
    (``follow_command=False``: the command only switches walking on), unless ``overrides``
    says otherwise.
    Returns the settings with ``speed`` (m/s, whole gait cycles within ``[t0, t1]``,
    :func:`steady_speed`), ``min_sm`` and ``median_sm`` (m, over every lift-off; NaN without
    one), ``liftoffs`` (count), ``other_losses`` and ``other_min_sm`` (m), ``swing_min_sm``
    (m), ``step_period`` (s), ``error`` (controller code), ``fell`` (terminated) and ``wall``
    (s).
    """
    policy = CrawlPolicy(robot=robot, **({"follow_command": False} | overrides))
    env = _SwingMargins(
        gym.make("BertCrawl-v0", time_limit=t1, command_velocity=command, robot=robot)
    )
    try:
        traj = run_episode(env, policy, seed=seed)
    finally:
        env.close()
    swing = np.array(env.margins)[traj.phase == Phase.STEP]
    swing = swing[np.isfinite(swing)]
    speed, period = steady_speed(traj.time, traj.trunk_position[:, 0], traj.liftoffs, t0)
    margins = traj.margins
    others = np.array([lo["margin"] for lo in traj.unplanned_contact_losses])
    return {
        "overrides": dict(overrides),
        "speed": speed,
        "min_sm": float(margins.min()) if margins.size else float("nan"),
        "median_sm": float(np.median(margins)) if margins.size else float("nan"),
        "liftoffs": int(margins.size),
        "other_losses": int(others.size),
        "other_min_sm": float(others.min()) if others.size else float("nan"),
        "swing_min_sm": float(swing.min()) if swing.size else float("nan"),
        "step_period": period,
        "error": int(traj.error),
        "fell": bool(traj.terminated),
        "wall": float(traj.wall_time),
    }


class _SwingMargins(gym.Wrapper):
    """Records the true margin (``info["stability_margin"]``, m) of every step, NaN unless
    exactly three legs touch the ground (:func:`policies.harness.touching`)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.margins: list[float] = []

    def step(self, action: Any) -> tuple[Any, ...]:
        out = self.env.step(action)
        info = out[-1]
        three = int(np.sum(touching(info))) == 3
        self.margins.append(float(info["stability_margin"]) if three else float("nan"))
        return out


def steady_speed(
    time: np.ndarray, x: np.ndarray, liftoffs: list[dict[str, Any]], t0: float
) -> tuple[float, float]:
    """Steady speed (m/s) and mean step period (s) after ``t0``, locked to the gait's phase.

    The trunk sways fore and aft by centimetres within each step (Move CoG), so the travel
    between two arbitrary times is off by up to a sway per window. Measured instead between
    lift-offs of one leg (whole gait cycles of four steps): from its first lift-off after ``t0``
    to its last one. With fewer than two such lift-offs, the plain window from ``t0`` to the
    end (NaN period).
    """
    late = [lo for lo in liftoffs if lo["time"] >= t0]
    period = float(np.mean(np.diff([lo["time"] for lo in late]))) if len(late) > 1 else np.nan
    if late:
        leg = late[0]["leg"]
        times = [lo["time"] for lo in late if lo["leg"] == leg]
        if len(times) > 1:
            i = np.searchsorted(time, [times[0] - 1e-9, times[-1] - 1e-9])
            return float((x[i[1]] - x[i[0]]) / (time[i[1]] - time[i[0]])), period
    i0 = int(np.searchsorted(time, t0 - 1e-9))
    if len(time) <= i0 + 1:
        return float("nan"), period
    return float((x[-1] - x[i0]) / (time[-1] - time[i0])), period


def grid(name: str) -> list[dict[str, Any]]:
    """The settings swept: ``"small"`` (one knob at a time), ``"full"`` (adds combinations) or
    ``"overlap"`` (the overlapped phases of ``policies.crawl.overlap`` on the thesis defaults
    and on the fastest pace anchor)."""
    base: list[dict[str, Any]] = [{}]
    if name == "overlap":
        from policies.crawl.pace import PACES

        top = dict(PACES[-1][1])
        on_defaults = [{"unload_overlap": u} for u in (0.5, 1.0)] + [{"load_overlap": 0.5}]
        unload = [top | {"unload_overlap": u} for u in (0.25, 0.5, 0.65, 0.75, 0.8, 0.9, 1.0)]
        load = [top | {"load_overlap": f} for f in (0.25, 0.5, 1.0)]
        both = [
            top | {"unload_overlap": u, "load_overlap": f}
            for u, f in ((0.4, 0.25), (0.6, 0.375), (0.8, 0.5), (0.9, 0.4), (0.9, 0.5), (0.9, 0.6))
        ]
        both += [top | {"unload_overlap": u, "load_overlap": 0.5} for u in (0.85, 0.95, 1.0)]
        return base + on_defaults + [top] + unload + load + both
    fast = {"unload_time": 0.3, "load_time": 0.3, "step_time": 0.5, "stance_time": 0.1}
    single: list[dict[str, Any]] = [
        {"unload_time": 0.3, "load_time": 0.3},
        {"step_time": 0.5},
        {"min_move_time": 0.5},
        {"cog_speed": 0.2, "min_move_time": 0.5},
        {"step_length": 0.07},
        fast,
        {**fast, "min_move_time": 0.5, "cog_speed": 0.2},
    ]
    if name == "small":
        return base + single
    combos = [
        transitions(scale) | {"step_length": length}
        for length in (0.06, 0.07, 0.08)
        for scale in (1.0, 0.75, 0.5)
    ]
    # Unload kept (it ends at lift-off), Stance, Step and Load short; then Move CoG
    quick = {"unload_time": 0.6, "load_time": 0.3, "step_time": 0.4, "stance_time": 0.1}
    combos += [quick | {"step_length": length} for length in (0.06, 0.07, 0.08, 0.09)]
    combos += [
        quick | {"step_length": 0.08, "unload_time": 0.45},
        quick | {"step_length": 0.08, "cog_speed": 0.12},
        quick | {"step_length": 0.08, "cog_speed": 0.14},
        quick | {"step_length": 0.09, "cog_speed": 0.12},
        quick | {"step_length": 0.08, "cog_speed": 0.12, "unload_time": 0.5},
        quick | {"step_length": 0.08, "cog_speed": 0.12, "min_move_time": 0.6},
    ]
    return base + single + combos


def transitions(scale: float) -> dict[str, float]:
    """Stance, Unload, Step and Load of the default gait scaled by ``scale``; Move CoG (its
    ``cog_speed`` and ``min_move_time``) kept: it is bound by the surge mode (pace.py)."""
    return {
        "stance_time": round(0.2 * scale, 3),
        "unload_time": round(0.6 * scale, 3),
        "load_time": round(0.6 * scale, 3),
        "step_time": round(0.8 * scale, 3),
    }


def label(overrides: dict[str, Any]) -> str:
    """A short text of the overrides (``defaults`` for none)."""
    return ", ".join(f"{k}={v:g}" for k, v in overrides.items()) or "defaults"


def table(rows: list[dict[str, Any]]) -> str:
    """A Markdown table of measured rows (mm/s, cm, s)."""
    lines = [
        "| settings | speed mm/s | min SM cm | median SM cm | swing min SM cm | step period s "
        "| lift-offs | error |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        swing = r.get("swing_min_sm", float("nan")) * 100  # rows saved before it was measured
        lines.append(
            f"| {label(r['overrides'])} | {r['speed'] * 1e3:.2f} | {r['min_sm'] * 100:.2f} | "
            f"{r['median_sm'] * 100:.2f} | {swing:.2f} | {r['step_period']:.2f} | "
            f"{r['liftoffs']} | {r['error']}{' fell' if r['fell'] else ''} |"
        )
    return "\n".join(lines)


def plot(rows: list[dict[str, Any]], out: Path, marked: list[dict[str, Any]] | None = None) -> None:
    """Steady speed (mm/s) against min SM at lift-off (cm), one point per row, to ``out``.

    Rows whose overrides are in ``marked`` are drawn as stars (the pace mapping's settings).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from policies.crawl.params import GaitParams

    stars = [GaitParams(**m) for m in marked or []]
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    for r in rows:
        star = GaitParams(**r["overrides"]) in stars
        colour = "tab:red" if r["error"] or r["fell"] else ("tab:orange" if star else "tab:blue")
        ax.scatter(
            r["min_sm"] * 100,
            r["speed"] * 1e3,
            marker="*" if star else "o",
            s=160 if star else 30,
            c=colour,
            zorder=3 if star else 2,
        )
        if not r["overrides"]:
            ax.annotate(
                " thesis defaults", (r["min_sm"] * 100, r["speed"] * 1e3), fontsize=8, va="top"
            )
    ax.axvline(2.9, color="grey", ls="--", lw=1)
    ax.axhline(7.5, color="grey", ls=":", lw=1)
    ax.text(2.9, ax.get_ylim()[0], " SM bar 2.9 cm", fontsize=8, color="grey", va="bottom")
    ax.text(ax.get_xlim()[0], 7.5, " speed bar 7.5 mm/s", fontsize=8, color="grey", va="bottom")
    ax.set_xlabel("min true stability margin at lift-off [cm]")
    ax.set_ylabel("steady speed, t = 20-60 s [mm/s]")
    ax.set_title("Crawl gait, flat ground: speed vs margin (stars: the pace mapping's anchors)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", choices=("small", "full", "overlap"), default="small")
    parser.add_argument("--t0", type=float, default=T0, help="start of the steady window, s")
    parser.add_argument("--t1", type=float, default=T1, help="end of the walk, s")
    parser.add_argument("--json", type=Path, default=None, help="also write the rows here")
    parser.add_argument("--out", type=Path, default=Path("docs/img/gait-speed.png"))
    parser.add_argument("--only", default=None, help="one JSON dict of overrides instead")
    parser.add_argument("--from-json", type=Path, default=None, help="plot rows saved before")
    args = parser.parse_args()
    if args.from_json is not None:
        rows = json.loads(args.from_json.read_text())
    else:
        rows = []
        todo = grid(args.grid) if args.only is None else [json.loads(args.only)]
        for overrides in todo:
            row = measure(overrides, args.t0, args.t1)
            rows.append(row)
            print(table([row]).splitlines()[-1], f"({row['wall']:.0f} s wall)", flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))
    from policies.crawl.pace import CANDIDATES

    plot(rows, args.out, marked=[dict(c) for c in CANDIDATES])
    sys.stdout.write(table(rows) + "\n")


if __name__ == "__main__":
    main()
