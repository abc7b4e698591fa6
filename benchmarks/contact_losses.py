"""Benchmark: the expert's short losses of foot contact, classified (issue 25).

    python benchmarks/contact_losses.py [--size ci|full] [--seconds S] [--seed 0]
                                        [--courses flat,tiles12] [--param KEY=VALUE ...]
                                        [--out runs/contact_losses]

Every walk of the expert showed about two losses of foot contact shorter than 0.2 s per
lift-off. This benchmark walks each course of :data:`COURSES` (``--size ci``: 20 s on flat
ground; ``full``: 120 s on every course) with the expert (defaults, or ``--param`` overrides
of :class:`policies.crawl.params.GaitParams`), records the env's 50 Hz ``info["contact"]``
and, at MuJoCo's 1 ms substeps, every foot's height, vertical speed, penetration and normal
force, and classifies every loss of a foot's contact that lasts under :data:`SHORT` s
(:func:`classify`):

* ``landing``: the foot had been in the air (a loss of at least :data:`SHORT` s, its swing)
  that ended within :data:`LANDING_WINDOW` s before: a landing bounce (Step, Load);
* ``sliding``: else, in the :data:`CONE_STEPS` control steps before the loss the foot's
  tangential force was at least :data:`CONE_RATIO` of its normal force (µ = 0.3, thesis ch. 5):
  the foot slides at the friction cone (Move CoG, Unload);
* ``other``: neither.

Each landing is also measured at the substeps (:func:`landings`): the foot's vertical speed at
touch-down (m/s), its deepest penetration (m), its peak normal force (N), the delay of the
Step -> Load transition (eq. 4.5 contact detection, s) and, for a landing that bounces, when
in Load the foot leaves the ground again.

Written to ``--out``: ``contact_losses.json`` (per course the table, the lift-off margins, the
speed and the landings).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from bert_gym.robot import LEG_NAMES, N_LEGS
from bert_gym.substeps import SubstepRecorder, foot_forces
from policies.crawl.fsm import Phase
from policies.crawl.policy import CrawlPolicy
from policies.harness import run_episode
from policies.saved import parse_policy_params

SHORT: Final[float] = 0.2  # s, a loss of contact shorter than this is a short loss
LANDING_WINDOW: Final[float] = 0.3  # s after a swing's touch-down in which a loss is a bounce
CONE_STEPS: Final[int] = 3  # control steps before a loss searched for a foot at the cone
CONE_RATIO: Final[float] = 0.29  # |F_t| / F_n at which a foot slides (µ = 0.3, thesis ch. 5)
CLASSES: Final[tuple[str, ...]] = ("sliding", "landing", "other")
# s: a short loss whose foot stayed off the ground at the substeps at least this long really
# lifted (a bounce); shorter ones are the 1-3 ms hops of a foot on the stiff contact, which a
# 50 Hz sample happens to fall on
LIFT: Final[float] = 0.005
COURSES: Final[Mapping[str, str | dict[str, Any]]] = {
    "flat": "flat",  # the 0.4 m course (terrains.COURSE_LENGTH)
    "tiles12": {"kind": "tiles", "max_height": 0.012},
}
SIZES: Final[Mapping[str, tuple[float, tuple[str, ...]]]] = {
    "ci": (20.0, ("flat",)),
    "full": (120.0, tuple(COURSES)),
}


@dataclass
class Walk:
    """One recorded walk. Control-step arrays (``n`` rows, 50 Hz, the state after the step):
    ``time`` (s), ``contact`` (n, 4) bools, ``normal`` and ``tangential`` (n, 4) forces per foot
    (N), the controller's ``phase`` and ``leg`` of the action that led there. Substep arrays
    (``N`` rows, 1 kHz, the state at the start of each MuJoCo step): ``sub_time`` (s),
    ``sub_z`` (m, foot centre, world), ``sub_vz`` (m/s), ``sub_gap`` (m, deepest contact
    distance, < 0 penetration, NaN without contact), ``sub_force`` (N, normal) per foot and
    ``sub_shoulder`` (m, height of each hip axis, world). ``extra``: per control step the
    controller's ``a`` (a_des), ``f45`` (N, eq. 4.5 on the swing leg) and ``cmd`` (m, the
    selected leg's commanded foot in F).
    ``liftoff_margins`` (m, Def. 4.3), ``distance`` (m), ``sim_time`` (s)."""

    time: np.ndarray
    contact: np.ndarray
    normal: np.ndarray
    tangential: np.ndarray
    phase: np.ndarray
    leg: np.ndarray
    sub_time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sub_z: np.ndarray = field(default_factory=lambda: np.zeros((0, N_LEGS)))
    sub_vz: np.ndarray = field(default_factory=lambda: np.zeros((0, N_LEGS)))
    sub_gap: np.ndarray = field(default_factory=lambda: np.zeros((0, N_LEGS)))
    sub_force: np.ndarray = field(default_factory=lambda: np.zeros((0, N_LEGS)))
    sub_shoulder: np.ndarray = field(default_factory=lambda: np.zeros((0, N_LEGS)))
    liftoff_margins: np.ndarray = field(default_factory=lambda: np.zeros(0))
    distance: float = 0.0
    sim_time: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def dt(self) -> float:
        """Control period, s."""
        return float(self.time[1] - self.time[0]) if len(self.time) > 1 else 0.02


@dataclass(frozen=True)
class Loss:
    """One loss of a foot's contact: ``leg``, its first control step without contact
    ``start`` (index), ``steps`` without contact, its class (:data:`CLASSES`), the phase of
    the controller when it began and ``air`` (s), the longest time the foot was off the ground
    at the substeps around the samples that saw it off (NaN without substeps)."""

    leg: int
    start: int
    steps: int
    kind: str
    phase: int
    air: float = float("nan")

    @property
    def lift(self) -> bool:
        """The foot really left the ground (off for at least :data:`LIFT` s at the substeps),
        not a numerical hop."""
        return self.air >= LIFT


def contact_runs(contact: np.ndarray) -> list[tuple[int, int, int]]:
    """Every run of control steps without contact that follows contact, per foot: ``(leg,
    start, steps)``; a run still open at the end of the record is left out (its length is
    unknown), as is one before the foot's first contact."""
    runs = []
    for leg in range(contact.shape[1]):
        c = contact[:, leg].astype(bool)
        start = -1
        for i in range(1, len(c)):
            if c[i - 1] and not c[i]:
                start = i
            elif c[i] and not c[i - 1] and start >= 0:
                runs.append((leg, start, i - start))
                start = -1
    return sorted(runs, key=lambda r: (r[1], r[0]))


def classify(walk: Walk) -> list[Loss]:
    """Every short loss of ``walk`` (shorter than :data:`SHORT` s), classified as the module
    docstring says: ``landing`` if the foot's last long loss (its swing) ended within
    :data:`LANDING_WINDOW` s before, else ``sliding`` if ``tangential / normal`` reached
    :data:`CONE_RATIO` in the :data:`CONE_STEPS` steps before, else ``other``."""
    dt = walk.dt
    short = max(1, round(SHORT / dt))  # steps: a loss of fewer is short
    window = round(LANDING_WINDOW / dt)
    last_landing = np.full(walk.contact.shape[1], -(10**9))  # step of each foot's touch-down
    losses = []
    for leg, start, steps in contact_runs(walk.contact):
        if steps >= short:
            last_landing[leg] = start + steps
            continue
        lo = max(0, start - CONE_STEPS)
        normal = walk.normal[lo:start, leg]
        tangential = walk.tangential[lo:start, leg]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(normal > 0.0, tangential / normal, 0.0)
        if start - last_landing[leg] <= window:
            kind = "landing"
        elif ratio.size and float(ratio.max()) >= CONE_RATIO:
            kind = "sliding"
        else:
            kind = "other"
        air = air_time(walk, leg, start, steps)
        losses.append(Loss(leg, start, steps, kind, int(walk.phase[start]), air))
    return losses


def air_time(walk: Walk, leg: int, start: int, steps: int) -> float:
    """The longest run of substeps (s) without contact of ``leg``'s foot that holds one of the
    control samples ``start .. start + steps - 1``; NaN if ``walk`` has no substeps. Sample
    ``k`` is the state at ``time[k]``, the start of the substep recorded at that time."""
    if len(walk.sub_time) == 0:
        return float("nan")
    free = np.isnan(walk.sub_gap[:, leg])
    sub_dt = float(walk.sub_time[1] - walk.sub_time[0])
    longest = 0
    for k in range(start, start + steps):
        j = int(np.searchsorted(walk.sub_time, walk.time[k] - 0.5 * sub_dt))
        if j >= len(free) or not free[j]:
            continue
        a, b = j, j
        while a > 0 and free[a - 1]:
            a -= 1
        while b + 1 < len(free) and free[b + 1]:
            b += 1
        longest = max(longest, b - a + 1)
    return longest * sub_dt


def table(walk: Walk, losses: Sequence[Loss]) -> dict[str, Any]:
    """The classification of ``losses`` as counts, with the lift-offs, the speed (m/s) and the
    lowest lift-off margin (m) of ``walk``; ``landing_by_phase`` counts the bounces by the
    phase (name) they began in."""
    counts = {kind: sum(1 for loss in losses if loss.kind == kind) for kind in CLASSES}
    lifts = {
        f"{kind}_lifts": sum(1 for x in losses if x.kind == kind and x.lift) for kind in CLASSES
    }
    by_phase: dict[str, int] = {}
    for loss in losses:
        if loss.kind == "landing":
            name = Phase(loss.phase).name if loss.phase >= 0 else "?"
            by_phase[name] = by_phase.get(name, 0) + 1
    margins = walk.liftoff_margins
    return {
        "liftoffs": len(margins),
        "short_losses": len(losses),
        **counts,
        **lifts,
        "landing_by_phase": by_phase,
        "walk_speed": walk.distance / walk.sim_time if walk.sim_time > 0 else 0.0,
        "min_liftoff_sm": float(margins.min()) if len(margins) else float("nan"),
        "median_liftoff_sm": float(np.median(margins)) if len(margins) else float("nan"),
    }


class _RecordingPolicy(CrawlPolicy):
    """The expert, recording per action its phase, leg, load coordinate ``a_des``, the eq. 4.5
    force estimate on the swing leg (N) and the commanded foot of its selected leg (m, F)."""

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        self.rows: dict[str, list[Any]] = {"phase": [], "leg": [], "a": [], "f45": [], "cmd": []}

    def predict(self, observation_: np.ndarray, *args: Any, **kwargs: Any) -> Any:
        """As :meth:`CrawlPolicy.predict`, recording the telemetry of the action."""
        action, state = super().predict(observation_, *args, **kwargs)
        tel = self.telemetry[0]
        sol = state[0].equilibrium
        rows = self.rows
        rows["phase"].append(tel.phase)
        rows["leg"].append(tel.selected_leg)
        rows["a"].append(tel.a_des)
        rows["f45"].append(tel.contact_force)
        rows["cmd"].append(np.full(3, np.nan) if sol is None else sol.feet[tel.selected_leg])
        return action, state


def walk(
    terrain: str | dict[str, Any],
    seconds: float,
    seed: int = 0,
    params: Mapping[str, Any] | None = None,
    substeps: bool = True,
) -> Walk:
    """The expert (``params`` override :class:`GaitParams`) walking ``terrain`` for ``seconds``
    of simulated time from reset ``seed``, recorded as a :class:`Walk` (with the 1 kHz arrays
    if ``substeps``)."""
    env = gym.make("BertCrawl-v0", terrain=terrain, time_limit=seconds)
    sim = env.unwrapped
    hook = SubstepRecorder.install(sim) if substeps else None
    policy = _RecordingPolicy(**dict(params or {}))
    rows: dict[str, list[Any]] = {"time": [], "contact": [], "normal": [], "tangential": []}

    def until(info: dict[str, Any]) -> bool:
        normal, tangential = foot_forces(sim)
        rows["time"].append(float(sim.data.time))
        rows["contact"].append(np.asarray(info["contact"], dtype=bool).copy())
        rows["normal"].append(normal)
        rows["tangential"].append(tangential)
        return False

    traj = run_episode(env, policy, seed=seed, until=until)
    env.close()
    rec = policy.rows
    out = Walk(
        time=np.array(rows["time"]),
        contact=np.array(rows["contact"]),
        normal=np.array(rows["normal"]),
        tangential=np.array(rows["tangential"]),
        phase=np.array(rec["phase"]),
        leg=np.array(rec["leg"]),
        liftoff_margins=traj.margins,
        distance=traj.distance,
        sim_time=traj.sim_time,
        extra={"a": np.array(rec["a"]), "f45": np.array(rec["f45"]), "cmd": np.array(rec["cmd"])},
    )
    if hook is not None:
        out.sub_time = np.array(hook.time)
        out.sub_z, out.sub_vz = np.array(hook.z), np.array(hook.vz)
        out.sub_gap, out.sub_force = np.array(hook.gap), np.array(hook.force)
        out.sub_shoulder = np.array(hook.shoulder)
    return out


@dataclass(frozen=True)
class Landing:
    """One swing's touch-down, at the substeps: ``leg``, ``time`` (s, the first substep in
    contact), the foot centre's vertical ``speed`` then (m/s, < 0 down), its deepest
    ``penetration`` (m) and ``peak_force`` (N) in the first :data:`IMPACT` s, ``detection``
    (s from touch-down to the first action of Load on this leg: eq. 4.5's contact), ``lifts``
    (short losses with a real lift, :attr:`Loss.lift`, in :data:`LANDING_WINDOW` s after)."""

    leg: int
    time: float
    speed: float
    penetration: float
    peak_force: float
    detection: float
    lifts: int


IMPACT: Final[float] = 0.05  # s after touch-down in which the impact is measured


def landings(walk: Walk, losses: Sequence[Loss]) -> list[Landing]:
    """Every touch-down of ``walk`` after a swing (a loss of at least :data:`SHORT` s), measured
    at the substeps (empty without them)."""
    if len(walk.sub_time) == 0:
        return []
    dt = walk.dt
    short = max(1, round(SHORT / dt))
    window = round(LANDING_WINDOW / dt)
    sub_dt = float(walk.sub_time[1] - walk.sub_time[0])
    touching = ~np.isnan(walk.sub_gap)
    out = []
    for leg, start, steps in contact_runs(walk.contact):
        k = start + steps  # the first control step in contact again
        if steps < short:
            continue
        lo = int(np.searchsorted(walk.sub_time, walk.time[k - 1]))
        hi = int(np.searchsorted(walk.sub_time, walk.time[k] + 0.5 * sub_dt))
        hit = np.flatnonzero(touching[lo:hi, leg])
        if not len(hit):
            continue
        td = lo + int(hit[0])
        impact = slice(td, td + round(IMPACT / sub_dt))
        load = [
            i
            for i in range(k - short, min(k + 2 * short, len(walk.phase)))
            if walk.phase[i] == Phase.LOAD and walk.leg[i] == leg
        ]
        detection = walk.time[load[0]] - dt - walk.sub_time[td] if load else float("nan")
        lifts = sum(1 for x in losses if x.leg == leg and 0 <= x.start - k <= window and x.lift)
        out.append(
            Landing(
                leg,
                float(walk.sub_time[td]),
                float(walk.sub_vz[td, leg]),
                float(-np.nanmin(walk.sub_gap[impact, leg])),
                float(walk.sub_force[impact, leg].max()),
                float(detection),
                lifts,
            )
        )
    return out


def landing_summary(found: Sequence[Landing]) -> dict[str, Any]:
    """Medians and ranges of ``found``: touch-down speed (m/s), penetration (m), peak force
    (N), detection delay (s), and how many landings lifted off again."""
    if not found:
        return {"landings": 0}
    out: dict[str, Any] = {"landings": len(found), "bounced": sum(x.lifts > 0 for x in found)}
    for name in ("speed", "penetration", "peak_force", "detection"):
        v = np.array([getattr(x, name) for x in found])
        out[name] = {"median": float(np.median(v)), "min": float(v.min()), "max": float(v.max())}
    return out


def plot_bounce(walk: Walk, landing: Landing, path: Path, before: float = 0.1) -> None:
    """``landing`` of ``walk`` over 0.5 s from ``before`` s before touch-down, at the substeps:
    the foot's height above the ground it touched (and its command, in F: on level ground F's
    z is the world's), its shoulder's rise, the normal force against eq. 4.5's estimate and
    the 50 Hz samples without contact, the foot's vertical speed; Step and Load shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bert_gym.robot import THESIS

    leg, r = landing.leg, THESIS.foot_radius
    st = walk.sub_time
    td = int(np.searchsorted(st, landing.time))
    sub = slice(int(np.searchsorted(st, landing.time - before)), td + round(0.5 / 1e-3))
    ground = walk.sub_z[td, leg] - r - walk.sub_gap[td, leg]
    t = (st[sub] - landing.time) * 1e3  # ms from touch-down
    k = slice(*(int(np.searchsorted(walk.time, x)) for x in (st[sub][0], st[sub][-1])))
    tk = (walk.time[k] - landing.time) * 1e3
    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    height = (walk.sub_z[sub, leg] - r - ground) * 1e3
    ax[0].plot(t, height, label="foot above the ground (substeps)")
    ax[0].step(
        tk - 20, (walk.extra["cmd"][k, 2] - r - ground) * 1e3, where="post", label="commanded (F)"
    )
    ax[0].set_ylabel("mm")
    ax[0].set_ylim(-6, 12)
    ax[1].plot(t, height, label="foot above the ground")
    rise = (walk.sub_shoulder[sub, leg] - walk.sub_shoulder[td, leg]) * 1e3
    ax[1].plot(t, rise, label="its shoulder's rise since touch-down")
    ax[1].set_ylim(-0.5, max(2.0, float(np.nanmax(rise)) + 0.5))
    ax[1].set_ylabel("mm")
    ax[2].plot(t, walk.sub_force[sub, leg], lw=0.8, label="normal force (substeps)")
    stepping = walk.phase[k] == Phase.STEP
    ax[2].plot(tk[stepping], walk.extra["f45"][k][stepping], "o", ms=3, label="eq. 4.5 in Step")
    off = ~walk.contact[k, leg]
    ax[2].plot(tk[off], np.zeros(int(off.sum())), "rx", label="50 Hz sample: no contact")
    ax[2].set_ylabel("N")
    ax[2].set_ylim(-0.5, 8)
    ax[3].plot(t, walk.sub_vz[sub, leg] * 1e3)
    ax[3].set_ylabel("foot vertical speed, mm/s")
    ax[3].set_xlabel("ms from touch-down")
    for a in ax:
        for phase, colour in ((Phase.STEP, "tab:blue"), (Phase.LOAD, "tab:orange")):
            on = (walk.phase[k] == phase) & (walk.leg[k] == leg)
            for i in np.flatnonzero(on):
                a.axvspan(tk[i] - 20, tk[i], color=colour, alpha=0.08, lw=0)
        a.grid(alpha=0.3)
    for a in ax[:3]:
        a.legend(fontsize=8, loc="upper right")
    name = LEG_NAMES[leg]
    fig.suptitle(
        f"{name} lands at {landing.speed * 1e3:.0f} mm/s (t = {landing.time:.2f} s); "
        "blue: Step, orange: Load",
        fontsize=10,
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(
    courses: Sequence[str], seconds: float, seed: int, params: Mapping[str, Any]
) -> dict[str, Any]:
    """Walk every course of ``courses`` (names of :data:`COURSES`), return per course the
    :func:`table`, the :func:`landing_summary` and the walks (key ``"walks"``, not JSON)."""
    out: dict[str, Any] = {"walks": {}}
    for name in courses:
        w = walk(COURSES[name], seconds, seed, params)
        found = classify(w)
        out[name] = {**table(w, found), **landing_summary(landings(w, found))}
        out["walks"][name] = w
    return out


def _markdown(results: Mapping[str, Any], courses: Sequence[str]) -> str:
    head = (
        "| course | lift-offs | short losses | sliding (lifts) | landing (lifts) | other | "
        "touch-down speed [mm/s] | peak force [N] | speed [mm/s] | SM min [mm] |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for name in courses:
        r = results[name]
        vz = f"{-1e3 * r['speed']['median']:.0f}" if "speed" in r else "-"
        force = f"{r['peak_force']['median']:.1f}" if "peak_force" in r else "-"
        rows.append(
            f"| {name} | {r['liftoffs']} | {r['short_losses']} | {r['sliding']} "
            f"({r['sliding_lifts']}) | {r['landing']} ({r['landing_lifts']}) | {r['other']} | "
            f"{vz} | {force} | {1e3 * r['walk_speed']:.2f} | {1e3 * r['min_liftoff_sm']:.1f} |"
        )
    return head + "\n".join(rows)


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", choices=tuple(SIZES), default="ci")
    parser.add_argument("--seconds", type=float, default=None, help="s of walk (default: size)")
    parser.add_argument("--seed", type=int, default=0, help="the env's reset seed")
    parser.add_argument("--courses", default=None, help=f"comma-separated, of {list(COURSES)}")
    parser.add_argument("--param", action="append", metavar="KEY=VALUE", help="expert keyword")
    parser.add_argument("--out", type=Path, default=Path("runs/contact_losses"))
    parser.add_argument("--figure", type=Path, default=None, help="PNG of the first bounce")
    args = parser.parse_args(argv)
    seconds, courses = SIZES[args.size]
    seconds = args.seconds if args.seconds is not None else seconds
    if args.courses is not None:
        courses = tuple(c for c in args.courses.split(",") if c)
        unknown = set(courses) - set(COURSES)
        if unknown:
            parser.error(f"--courses: unknown {sorted(unknown)}; known: {list(COURSES)}")
    try:
        params = parse_policy_params(args.param)  # the CLI's --param, VALUE as JSON
    except ValueError as error:
        parser.error(str(error))
    results = run(courses, seconds, args.seed, params)
    walks = results.pop("walks")
    print(_markdown(results, courses))
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {"seconds": seconds, "seed": args.seed, "params": params, "courses": results}
    (args.out / "contact_losses.json").write_text(json.dumps(summary, indent=1) + "\n")
    if args.figure is not None:
        for name in courses:
            w = walks[name]
            bounced = [x for x in landings(w, classify(w)) if x.lifts > 0]
            if bounced:
                plot_bounce(w, bounced[0], args.figure)
                print(f"figure: {args.figure} ({name}, t = {bounced[0].time:.2f} s)")
                break
    return 0


if __name__ == "__main__":
    sys.exit(main())
