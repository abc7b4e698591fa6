"""Benchmark: the drift from the virtual equilibrium with joint friction (thesis ch. 6).

    python benchmarks/drift.py [--size ci|full] [--frictions 0,0.01,0.02,0.03,0.05]
                               [--policy-kwargs '{"drift_compensation": "attitude"}']
                               [--out runs/drift] [--figure docs/img/drift.png]

The thesis closes (ch. 6) with: after each step the trunk oscillates about the desired virtual
equilibrium; with friction in the joints these oscillations make the robot drift slowly from it,
which degrades loading and unloading over long walks. This benchmark measures that claim. The
expert walks flat ground for ``--seconds`` of simulated time on Bert with Coulomb friction on the
output shafts (``robot={"joint_friction": f}``, Nm), for each ``f`` of ``--frictions``, and
records per control step the measured task coordinates against the desired ones, and per step of
the gait the load-coordinate error at the end of Unload and of Load.

Measured, per friction:

* **Attitude and height error in Stance** (:func:`stance_errors`): ``|z_b - z_b^des|`` (m),
  ``|roll - roll^des|`` and ``|pitch - pitch^des|`` (rad) over the control steps in the
  four-foot Stance, where the virtual equilibrium is held still (the measured coordinates are
  the observation's, eq. 2.4, from the encoders and the IMU); the median over the first and
  over the last quarter of the walk shows whether the error grows (the drift).
* **Load errors** (:func:`load_errors`), on the load coordinate of eq. 3.14,
  ``a_i = (3 lambda_i - sum_{j != i} lambda_j) / sum_j lambda_j`` of the selected leg (-1: it
  carries nothing, 0: a quarter of the weight; a change of 0.1 is 2.5 % of the weight): at
  Unload, ``a^des + 1`` when the foot left the ground (0: when the ramp had taken all its load;
  more: early, the rest thrown on the other feet at once); at the end of Load, ``|a - a^des|``
  from the feet's measured normal forces against the controller's ``a^des`` (telemetry).
* the distance walked, the steps, the lift-off margins (Def. 4.3) and how the episode ended.

Written to ``--out``: ``drift.json`` (every number above per friction) and, with ``--figure``,
the plot of the errors against time.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Final

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from bert_gym import observation
from policies.crawl.equilibrium import load_coordinate
from policies.crawl.fsm import Phase
from policies.crawl.policy import CrawlPolicy

SIZES: Final[Mapping[str, float]] = {"ci": 60.0, "full": 300.0}  # s of simulated walk
FRICTIONS: Final[tuple[float, ...]] = (0.0, 0.01, 0.02, 0.03, 0.05)  # Nm, the range
_TASK = observation.STRUCTURE["task_coordinates"]


def walk(
    friction: float, seconds: float, policy_kwargs: Mapping[str, Any] | None = None, seed: int = 0
) -> dict[str, np.ndarray | float | int | bool]:
    """One flat-ground walk of ``seconds`` (s) with ``friction`` (Nm) on every output shaft.

    Returns per control step ``time`` (s), ``phase``, ``selected`` (leg), ``task`` and
    ``task_des`` (``[x_b, z_b, roll, pitch]``, m and rad), ``a_des`` and ``fz`` (4 measured
    normal forces, N), and the episode's ``distance`` (m), ``steps``, ``margins`` (m, true SM at
    each of the expert's lift-offs), ``terminated`` and ``error``."""
    env = gym.make(
        "BertCrawl-v0",
        terrain="flat",
        robot={"joint_friction": float(friction)},
        time_limit=float(seconds),
    )
    policy = CrawlPolicy(**dict(policy_kwargs or {}))
    obs, info = env.reset(seed=seed)
    rows: dict[str, list] = {k: [] for k in ("time", "phase", "selected", "task", "task_des")}
    rows.update(a_des=[], fz=[])
    margins: list[float] = []
    stance_before = np.ones(4, dtype=bool)
    dt = env.unwrapped.dt
    t = 0.0
    terminated = truncated = False
    while not (terminated or truncated):
        action, _ = policy.predict(obs)
        tel = policy.telemetry[0]
        obs, _, terminated, truncated, info = env.step(action)
        t += dt
        contact = np.asarray(info["contact"], dtype=bool)
        leg = int(tel.selected_leg)
        if stance_before.all() and not contact[leg] and contact.sum() == 3:
            margins.append(float(info["stability_margin"]))
        stance_before = contact
        rows["time"].append(t)
        rows["phase"].append(int(tel.phase))
        rows["selected"].append(leg)
        rows["task"].append(obs[_TASK][:4].copy())
        rows["task_des"].append(np.asarray(tel.task_des, dtype=float).copy())
        rows["a_des"].append(float(tel.a_des))
        rows["fz"].append(np.asarray(info["contact_forces"], dtype=float).copy())
    env.close()
    out: dict[str, Any] = {k: np.asarray(v) for k, v in rows.items()}
    out.update(
        distance=float(info["distance"]),
        steps=int(policy.telemetry[0].step_count),
        margins=np.asarray(margins),
        terminated=bool(terminated),
        error=int(policy.telemetry[0].error),
    )
    return out


def stance_errors(run: Mapping[str, Any]) -> dict[str, list[float]]:
    """Median ``|measured - desired|`` of ``z_b`` (m), roll and pitch (rad) over the Stance
    control steps of the first and of the last quarter of the walk: ``{name: [first, last]}``."""
    time, phase = np.asarray(run["time"]), np.asarray(run["phase"])
    err = np.abs(np.asarray(run["task"]) - np.asarray(run["task_des"]))
    quarter = time[-1] / 4 if len(time) else 0.0
    stance = phase == int(Phase.STANCE)
    out: dict[str, list[float]] = {}
    for col, name in ((1, "z_b"), (2, "roll"), (3, "pitch")):
        values = []
        for window in (time <= quarter, time > 3 * quarter):
            sel = stance & window
            values.append(float(np.median(err[sel, col])) if sel.any() else float("nan"))
        out[name] = values
    return out


def load_errors(run: Mapping[str, Any]) -> dict[str, list[tuple[float, float]]]:
    """Per step of the gait, ``(time s, error)`` in the order of the walk, on eq. 3.14's load
    coordinate ``a`` of the selected leg. ``"unload"``: ``a^des + 1`` when the selected foot
    lost contact in Unload or Step (0: it left the ground when the ramp had taken all its
    load; more: it left early, the load it still had to shed thrown on the others at once).
    ``"load"``: ``|a - a^des|`` from the measured normal forces in the last tick of Load."""
    phase, selected = np.asarray(run["phase"]), np.asarray(run["selected"])
    fz, a_des = np.asarray(run["fz"]), np.asarray(run["a_des"])
    time = np.asarray(run["time"])
    out: dict[str, list[tuple[float, float]]] = {"unload": [], "load": []}
    unloading = (phase == int(Phase.UNLOAD)) | (phase == int(Phase.STEP))
    down = fz[np.arange(len(phase)), selected] > 0.0
    lost = np.flatnonzero(unloading[1:] & down[:-1] & ~down[1:] & (selected[1:] == selected[:-1]))
    for k in lost:
        if a_des[k] >= -1.0:  # the previous step: still four feet, a^des defined
            out["unload"].append((float(time[k]), float(a_des[k]) + 1.0))
    load = phase == int(Phase.LOAD)
    for k in np.flatnonzero(load[:-1] & ~load[1:]):
        if fz[k].sum() > 0 and a_des[k] >= -1.0:
            error = abs(load_coordinate(fz[k], int(selected[k])) - float(a_des[k]))
            out["load"].append((float(time[k]), error))
    return out


def summary(friction: float, run: Mapping[str, Any]) -> dict[str, Any]:
    """The numbers of one walk: stance errors, load errors (median of the first and of the last
    quarter of the steps, and the largest), distance, steps, margins, ending."""
    loads = load_errors(run)
    load_summary = {}
    for name, pairs in loads.items():
        v = np.asarray([value for _, value in pairs])
        q = max(1, len(v) // 4)
        load_summary[name] = {
            "first": float(np.median(v[:q])) if len(v) else float("nan"),
            "last": float(np.median(v[-q:])) if len(v) else float("nan"),
            "max": float(v.max()) if len(v) else float("nan"),
            "n": len(v),
        }
    m = np.asarray(run["margins"])
    return {
        "joint_friction": friction,
        "stance": stance_errors(run),
        "load": load_summary,
        "distance": run["distance"],
        "steps": run["steps"],
        "sm_min": float(m.min()) if len(m) else None,
        "sm_median": float(np.median(m)) if len(m) else None,
        "terminated": run["terminated"],
        "error": run["error"],
    }


def plot(runs: Mapping[float, Mapping[str, Any]], path: Path) -> None:
    """Pitch and roll errors in Stance and the load error at Load's end against time, one line
    per friction."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for friction, run in runs.items():
        time, phase = np.asarray(run["time"]), np.asarray(run["phase"])
        stance = phase == int(Phase.STANCE)
        err = np.asarray(run["task"]) - np.asarray(run["task_des"])
        label = f"{friction:g} Nm"
        axes[0].plot(time[stance], np.degrees(err[stance, 3]), ".", ms=1.5, label=label)
        axes[1].plot(time[stance], np.degrees(err[stance, 2]), ".", ms=1.5, label=label)
        pairs = np.asarray(load_errors(run)["load"]).reshape(-1, 2)
        axes[2].plot(pairs[:, 0], pairs[:, 1], "o-", ms=3, label=label)
    axes[0].set_ylabel("pitch - pitch_des in Stance (deg)")
    axes[1].set_ylabel("roll - roll_des in Stance (deg)")
    axes[2].set_ylabel("|a - a_des| at Load's end")
    axes[2].set_xlabel("time (s)")
    axes[0].legend(markerscale=5, fontsize=8, title="joint friction")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle("Drift from the virtual equilibrium on flat ground (thesis ch. 6)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _frictions(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--frictions: comma-separated Nm, got {text!r}") from None
    if any(not 0.0 <= v <= 1.0 for v in values):
        raise argparse.ArgumentTypeError(f"--frictions: each in [0, 1] Nm, got {text!r}")
    return values


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", choices=tuple(SIZES), default="ci")
    parser.add_argument("--seconds", type=float, default=None, help="s of walk (default: size)")
    parser.add_argument("--frictions", type=_frictions, default=FRICTIONS)
    parser.add_argument("--policy-kwargs", type=json.loads, default={}, help="CrawlPolicy JSON")
    parser.add_argument("--out", type=Path, default=Path("runs/drift"))
    parser.add_argument("--figure", type=Path, default=None)
    args = parser.parse_args(argv)
    seconds = args.seconds if args.seconds is not None else SIZES[args.size]
    from tqdm import tqdm

    runs, rows = {}, []
    for friction in tqdm(args.frictions, desc="joint friction", unit="walk"):
        runs[friction] = walk(friction, seconds, args.policy_kwargs)
        rows.append(summary(friction, runs[friction]))
    args.out.mkdir(parents=True, exist_ok=True)
    doc = {"seconds": seconds, "policy_kwargs": args.policy_kwargs, "walks": rows}
    (args.out / "drift.json").write_text(json.dumps(doc, indent=2))
    for r in rows:
        s, ld = r["stance"], r["load"]
        print(
            f"{r['joint_friction']:5.3f} Nm: {r['distance']:.3f} m, {r['steps']} steps, "
            f"SM min {r['sm_min']}, pitch err {np.degrees(s['pitch'][0]):.3f}->"
            f"{np.degrees(s['pitch'][1]):.3f} deg, roll err {np.degrees(s['roll'][0]):.3f}->"
            f"{np.degrees(s['roll'][1]):.3f} deg, z err {1e3 * s['z_b'][0]:.2f}->"
            f"{1e3 * s['z_b'][1]:.2f} mm, unload |da| {ld['unload']['first']:.3f}->"
            f"{ld['unload']['last']:.3f} (max {ld['unload']['max']:.3f}), load |da| "
            f"{ld['load']['first']:.3f}->{ld['load']['last']:.3f}"
        )
    if args.figure is not None:
        plot(runs, args.figure)
        print(f"figure: {args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
