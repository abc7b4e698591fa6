"""``bert-crawl robustness``: a policy over a terrain suite with one parameter of the robot (or
of its sensors and actuation) scaled at a time.

    bert-crawl robustness --suite crossing --params spring_stiffness,trunk_mass,friction \\
        --scales 0.7,0.85,1,1.15,1.3 --out runs/robustness

For every parameter ``p`` and scale ``s`` it runs :func:`policies.evaluation.evaluate.evaluate`
over the suite with the env built as ``BertCrawl-v0`` with ``p`` at ``s`` times its nominal
value (the value of the robot in force: ``--env-kwargs '{"robot": ...}'``, default the
thesis' Bert) and every other parameter nominal. By default the controller is told nothing:
it keeps the nominal model, as a real robot's controller knows only its datasheet;
``--param robot=env`` tells it each cell's robot instead (the told controller's sweep), and
any ``--param KEY=VALUE`` sets one of its parameters (``bert-crawl evaluate --param``).

**Scales of a parameter whose nominal is 0** (joint friction, encoder and IMU noise, action
delay): scale ``s`` means ``s`` times the parameter's *reference* magnitude (:data:`REFERENCES`,
the single variations the expert is held to: 0.02 Nm of joint friction, 0.5 deg of noise, one
step of delay), so ``0`` is the nominal robot and ``1`` the reference. An integer parameter
(``action_delay``) is rounded to whole steps; the row records the value used.

Each cell is its own evaluation folder ``DIR/runs/<param>@<scale>/`` (``--resume`` finishes
them); cells that build the same env (scale 1 of every parameter with a non-zero nominal: the
nominal robot) are walked once, in the first one's folder.
``DIR/robustness.json`` holds ``{"config": ..., "rows": [{"param", "scale", "value",
"unit", "crossed", "episodes", "speed", "sm_min", "falls", "stops", "errors"}, ...]}`` (speed
in m/s over the crossed episodes, the least lift-off SM in m over all of them, None where
there is none); ``robustness.md`` a table, ``robustness.png`` the crossing rate and the least
margin against the scale, a line per parameter.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Final

from bert_gym import robot as bert_robot
from policies.evaluation.report import write_json
from policies.saved import PARAM_HELP, parse_policy_params
from policies.usage import (
    EXIT_USAGE,
    UsageError,
    check_env_kwargs,
    check_int,
    check_positive,
    parse_env_kwargs,
)

DEFAULT_SCALES: Final[tuple[float, ...]] = (0.7, 0.85, 1.0, 1.15, 1.3)
DEFAULT_OUT: Final[str] = "robustness"
# The reference magnitude of a parameter whose nominal is 0: scale s means s times this.
REFERENCES: Final[Mapping[str, float]] = {
    "joint_friction": 0.02,  # Nm on each output shaft
    "encoder_noise": math.radians(0.5),  # rad, std on every motor and joint angle
    "imu_noise": math.radians(0.5),  # rad, std on roll and pitch (and rad/s on the rates)
    "action_delay": 1.0,  # control steps
}
ENV_PARAMS: Final[Mapping[str, str]] = {  # the env's sensor/actuation arguments: unit
    "encoder_noise": "rad",
    "imu_noise": "rad",
    "action_delay": "steps",
}


@dataclasses.dataclass(frozen=True)
class Param:
    """A parameter the sweep scales: a scalar :class:`bert_gym.robot.Robot` field (``robot``)
    or one of the env's sensor/actuation arguments; ``unit`` as documented there."""

    name: str
    on_robot: bool
    unit: str
    integer: bool = False

    def value(self, scale: float, base: bert_robot.Robot) -> float | int:
        """The parameter at ``scale`` of its nominal (of its reference where the nominal is 0)."""
        nominal = float(getattr(base, self.name)) if self.on_robot else 0.0
        if nominal == 0.0:
            nominal = REFERENCES[self.name]
        value = scale * nominal
        return round(value) if self.integer else value


def sweepable() -> dict[str, Param]:
    """Every parameter the sweep can scale, by name: the Robot's scalar numeric fields (those
    with a nominal 0 need a :data:`REFERENCES` entry) and :data:`ENV_PARAMS`."""
    out = {}
    for name, f in bert_robot.FIELDS.items():
        default = getattr(bert_robot.THESIS, name)
        if isinstance(default, float) and (default != 0.0 or name in REFERENCES):
            out[name] = Param(name, True, f.metadata["unit"])
    for name, unit in ENV_PARAMS.items():
        out[name] = Param(name, False, unit, integer=name == "action_delay")
    return out


def cell_env_kwargs(
    param: Param, scale: float, env_kwargs: Mapping[str, Any]
) -> tuple[dict[str, Any], float | int]:
    """The env arguments of one cell (``env_kwargs`` with ``param`` at ``scale``) and the value."""
    kwargs = dict(env_kwargs)
    base = bert_robot.resolve(kwargs.get("robot"))
    value = param.value(scale, base)
    if param.on_robot:
        nominal = bert_robot.THESIS.to_dict()
        robot = {**base.to_dict(), param.name: value}
        changed = {k: v for k, v in robot.items() if v != nominal[k]}
        if changed or "robot" in kwargs:  # the thesis' Bert needs no robot argument
            kwargs["robot"] = changed
    elif value:
        kwargs[param.name] = value
    return kwargs, value


def _cell_dir(out: Path, param: str, scale: float) -> Path:
    return out / "runs" / f"{param}@{scale:g}"


def cell_row(
    param: Param, scale: float, value: float | int, episodes: Sequence[Mapping[str, Any]]
) -> dict[str, Any]:
    """One row of ``robustness.json`` from the cell's episode records."""
    crossed = [e for e in episodes if e["success"]]
    margins = [e["sm_min"] for e in episodes if e.get("sm_min") is not None]
    speeds = [e["speed"] for e in crossed if e.get("speed") is not None]
    errors: dict[str, int] = {}
    for e in episodes:
        if e.get("stop"):
            errors[e["error_name"]] = errors.get(e["error_name"], 0) + 1
    return {
        "param": param.name,
        "scale": scale,
        "value": value,
        "unit": param.unit,
        "crossed": len(crossed),
        "episodes": len(episodes),
        "speed": sum(speeds) / len(speeds) if speeds else None,
        "sm_min": min(margins) if margins else None,
        "falls": sum(1 for e in episodes if e.get("fall")),
        "stops": sum(1 for e in episodes if e.get("stop")),
        "errors": errors,
    }


def check_params(names: Sequence[str]) -> list[Param]:
    """The :class:`Param` of every name, or UsageError naming the unknown one and the choices."""
    known = sweepable()
    if not names:
        raise UsageError("--params: give at least one parameter")
    unknown = [n for n in names if n not in known]
    if unknown:
        raise UsageError(f"--params: unknown parameter(s) {unknown}; known: {sorted(known)}")
    return [known[n] for n in names]


def check_scales(scales: Sequence[float]) -> list[float]:
    """Scales: finite numbers >= 0, at least one, no repeats; UsageError otherwise."""
    if not scales:
        raise UsageError("--scales: give at least one scale")
    for s in scales:
        if isinstance(s, bool) or not isinstance(s, int | float) or not math.isfinite(s) or s < 0:
            raise UsageError(f"--scales: each scale must be a finite number >= 0, got {s!r}")
    if len(set(scales)) != len(scales):
        raise UsageError(f"--scales: a scale is repeated in {list(scales)}")
    return [float(s) for s in scales]


def robustness(
    suite: str | list[dict[str, Any]],
    params: Sequence[str],
    scales: Sequence[float] = DEFAULT_SCALES,
    policy: str = "expert",
    episodes: int = 1,
    seed: int = 0,
    workers: int = 2,
    time_limit: float = 420.0,
    out: str | Path = DEFAULT_OUT,
    resume: bool = False,
    progress: bool = False,
    env_kwargs: Mapping[str, Any] | None = None,
    policy_params: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Run the sweep (module docstring) and write its outputs; returns ``robustness.json``'s
    document. Bad input raises :class:`~policies.usage.UsageError` before any episode runs."""
    from policies.evaluation.evaluate import evaluate

    chosen = check_params(list(params))
    scales = check_scales(list(scales))
    env_kwargs = check_env_kwargs(dict(env_kwargs or {}))
    cells = []
    for p in chosen:
        for s in scales:
            try:
                kwargs, value = cell_env_kwargs(p, s, env_kwargs)
                bert_robot.resolve(kwargs.get("robot"))  # it must exist (ranges, the reach)
            except ValueError as err:
                raise UsageError(f"{p.name} at scale {s:g}: {err}") from None
            cells.append((p, s, value, kwargs))
    check_positive("time_limit", time_limit)
    check_int("episodes", episodes, 1)
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    config = {
        "suite": suite if isinstance(suite, str) else "custom",
        "policy": policy,
        "params": [p.name for p in chosen],
        "scales": scales,
        "references": {p.name: REFERENCES[p.name] for p in chosen if p.name in REFERENCES},
        "episodes": episodes,
        "seed": seed,
        "time_limit": time_limit,
        "env_kwargs": env_kwargs,
    }
    if policy_params:  # the expert's --param (robot "env": each cell's robot)
        config["policy_params"] = dict(policy_params)
    rows = []
    done: dict[str, dict[str, Any]] = {}  # the env arguments of a cell run -> its summary
    bar = _progress(len(cells), progress)
    for p, s, value, kwargs in cells:
        key = json.dumps(kwargs, sort_keys=True)
        if key in done:  # e.g. scale 1 of every parameter: the same robot, walked once
            rows.append(cell_row(p, s, value, done[key]["episodes"]))
            bar.update(1)
            continue
        cell = _cell_dir(out, p.name, s)
        summary = done[key] = evaluate(
            suite,
            policy=policy,
            episodes=episodes,
            seed=seed,
            out=cell,
            workers=workers,
            time_limit=time_limit,
            resume=resume and cell.exists(),
            plots=False,
            env_kwargs=kwargs,
            policy_params=dict(policy_params or {}),
        )
        rows.append(cell_row(p, s, value, summary["episodes"]))
        document = {"config": config, "rows": rows, "complete": len(rows) == len(cells)}
        write_json(out / "robustness.json", document)
        bar.update(1)
    bar.close()
    (out / "robustness.md").write_text(format_table(rows))
    plot(rows, out / "robustness.png")
    return document


def _progress(total: int, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc="robustness", unit="cell", disable=not enabled, file=sys.stderr)


def format_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """The rows as a markdown table (speed mm/s, SM cm)."""
    lines = [
        "| parameter | scale | value | crossed | speed [mm/s] | SM min [cm] | falls | stops |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        speed = "-" if r["speed"] is None else f"{r['speed'] * 1e3:.2f}"
        sm = "-" if r["sm_min"] is None else f"{r['sm_min'] * 1e2:.2f}"
        stops = ", ".join(f"{k} x{v}" for k, v in r["errors"].items()) or "0"
        lines.append(
            f"| {r['param']} | {r['scale']:g} | {r['value']:.4g}{_unit(r['unit'])} | "
            f"{r['crossed']}/{r['episodes']} | {speed} | {sm} | {r['falls']} | {stops} |"
        )
    return "\n".join(lines) + "\n"


def _unit(unit: str) -> str:
    return "" if unit in ("", "1") else f" {unit}"


def plot(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    """Crossing rate and least lift-off margin against the scale, a line per parameter."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    names = list(dict.fromkeys(r["param"] for r in rows))
    floor = -1.0  # cm: margins below are drawn at the floor, with their value
    for i, name in enumerate(names):
        mine = sorted((r for r in rows if r["param"] == name), key=lambda r: r["scale"])
        dx = 0.006 * (i - (len(names) - 1) / 2)  # lines that coincide stay apart
        x = [r["scale"] + dx for r in mine]
        style = dict(marker="osD^vP*X"[i % 8], label=name)
        top.plot(x, [r["crossed"] / r["episodes"] for r in mine], "-", **style)
        sm = [float("nan") if r["sm_min"] is None else r["sm_min"] * 100 for r in mine]
        line = bottom.plot(x, [max(v, floor) for v in sm], "-", **style)[0]
        for xi, v in zip(x, sm, strict=True):
            if v < floor:
                bottom.annotate(f"{v:.1f}", (xi, floor), textcoords="offset points",
                                xytext=(4, 4), fontsize=7, color=line.get_color())  # fmt: skip
    top.set_ylabel("courses crossed")
    top.set_ylim(-0.05, 1.05)
    top.legend(fontsize=8)
    bottom.axhline(2.5, color="0.5", lw=0.8, ls="--")
    bottom.set_ylim(floor - 0.3, None)
    bottom.set_ylabel(f"least lift-off SM (cm; < {floor:g} at {floor:g})")
    bottom.set_xlabel("scale of the nominal value (of the reference where it is 0)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --- command line ------------------------------------------------------------------------------
def _list(text: str, convert: Any, option: str) -> list[Any]:
    try:
        return [convert(v.strip()) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UsageError(f"{option}: a comma-separated list, got {text!r}") from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``bert-crawl robustness``."""
    parser.add_argument("--suite", default="crossing", help="suite name or JSON suite file")
    parser.add_argument("--params", required=True, help="comma-separated parameter names")
    parser.add_argument(
        "--scales",
        default=",".join(f"{s:g}" for s in DEFAULT_SCALES),
        help="comma-separated scales of the nominal value (default %(default)s)",
    )
    parser.add_argument("--policy", default="expert", help="'expert' or a saved model (.zip)")
    parser.add_argument("--episodes", type=int, default=1, help="episodes per course")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2, help="parallel episode processes")
    parser.add_argument("--time-limit", type=float, default=420.0, help="s of simulated time")
    parser.add_argument("--env-kwargs", default=None, help="JSON object of env arguments")
    parser.add_argument(
        "--param",
        metavar="KEY=VALUE",
        action="append",
        default=None,
        help=PARAM_HELP + " (robot=env: each cell's robot)",
    )
    parser.add_argument("--out", default=DEFAULT_OUT, help="output folder")
    parser.add_argument("--resume", action="store_true", help="finish an interrupted sweep")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """``bert-crawl robustness``: exit 0, or 2 on bad input (one line on stderr)."""
    try:
        document = robustness(
            args.suite,
            _list(args.params, str, "--params"),
            _list(args.scales, float, "--scales"),
            policy=args.policy,
            episodes=args.episodes,
            seed=args.seed,
            workers=args.workers,
            time_limit=args.time_limit,
            out=args.out,
            resume=args.resume,
            progress=not args.no_progress,
            env_kwargs=parse_env_kwargs(args.env_kwargs),
            policy_params=parse_policy_params(args.param),
        )
    except UsageError as err:
        print(f"bert-crawl robustness: {err}", file=sys.stderr)
        return EXIT_USAGE
    print(format_table(document["rows"]), end="")
    print(f"wrote {Path(args.out) / 'robustness.json'}, robustness.md, robustness.png")
    return 0
