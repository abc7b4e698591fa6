"""Benchmark: how long a stride the legs allow, and whether the rear foot reaches the front
foot's footprint (thesis ch. 4.2 and ch. 6, the optimal crawl of its reference [1]).

    python benchmarks/strides.py [--ratios 0.53,0.67,0.75,0.83,0.93] [--springs 4.0]
                                 [--out runs/strides] [--figure docs/img/strides.png]

The thesis (ch. 4.2) could not use the optimal crawl of McGhee and Frank [1]: its proof needs
each rear foot placed in the footprint of the front foot on the same side, and Bert's leg to
trunk length ratio, (l1 + l2) / l_hs = 0.16 / 0.3 = 0.53, is too short for that. Ch. 6 claims
that about 3/4 is "reasonably enough". This benchmark answers from the kinematics, the joint
limits of Tab. 4.1 and Alg. 3 alone (no simulator): for each ratio (equal thigh and shank) and
each knee configuration it finds the longest stride S with a periodic gait
(:func:`policies.crawl.workspace.longest_stride`) and the largest margin there. The footprint
is reached where S >= :func:`policies.crawl.workspace.footprint_stride` (the rear foot's centre
lands 2.5 cm behind the front foot's). Alg. 3's band keeps every knee 5 mm above the ground
(``policies.crawl.params.KNEE_CLEARANCE``): long legs on a low trunk would otherwise kneel.

Written to ``--out``: ``strides.json`` (per ratio and knee: the longest stride, its margin, the
largest margin at the thesis' S = 5 cm) and, with ``--figure``, the plot. About 1 min.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final

from bert_gym import robot as bert
from policies.crawl import workspace

RATIOS: Final[tuple[float, ...]] = (0.53, 0.67, 0.75, 0.83, 0.93)
KNEES: Final[tuple[str, ...]] = ("inside", "outside")
THESIS_STRIDE: Final[float] = 0.05  # m, GaitParams.step_length


def variant(ratio: float, knee: str, springs: float) -> bert.Robot:
    """Bert with thigh = shank = ``ratio * body_length / 2`` (m), ``knee`` and ``springs``
    (Nm/rad; the statics do not depend on it, the robot does)."""
    length = round(ratio * bert.THESIS.body_length / 2.0, 5)
    return bert.resolve(
        {"thigh_length": length, "shank_length": length, "knee": knee, "spring_stiffness": springs}
    )


def measure(ratio: float, knee: str, springs: float) -> dict[str, Any]:
    """The longest stride of one variant, its margin and the margin at the thesis' stride."""
    robot = variant(ratio, knee, springs)
    longest = workspace.longest_stride(robot)
    at_thesis = workspace.stride_margins(THESIS_STRIDE, robot)
    footprint = workspace.footprint_stride(robot)
    return {
        "ratio": ratio,
        "knee": knee,
        "leg_length": robot.thigh_length + robot.shank_length,
        "longest_stride": None if longest is None else longest[0],
        "margin_at_longest": None if longest is None else longest[1],
        "margin_at_5cm": max(at_thesis) if at_thesis else None,
        "footprint_stride": footprint,
        "reaches_footprint": longest is not None and longest[0] >= footprint - 1e-9,
    }


def plot(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """Longest stride against the ratio, one line per knee, the footprint stride dashed."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for knee, marker in zip(KNEES, ("o", "s"), strict=True):
        mine = [r for r in rows if r["knee"] == knee and r["longest_stride"] is not None]
        ax.plot(
            [r["ratio"] for r in mine],
            [100 * r["longest_stride"] for r in mine],
            marker=marker,
            label=f"knee {knee}",
        )
        for r in mine:
            ax.annotate(
                f"SM {100 * r['margin_at_longest']:.1f}",
                (r["ratio"], 100 * r["longest_stride"]),
                textcoords="offset points",
                xytext=(4, -12 if knee == "inside" else 6),
                fontsize=7,
            )
    ax.axhline(100 * rows[0]["footprint_stride"], ls="--", c="k", lw=1, label="footprint of [1]")
    ax.axvline(0.53, ls=":", c="grey", lw=1)
    ax.margins(x=0.08, y=0.12)
    ax.set_xlabel("leg to trunk length ratio (l1 + l2) / l_hs (Bert: 0.53)")
    ax.set_ylabel("longest stride S (cm)")
    ax.set_title("Longest periodic stride (kinematics, Tab. 4.1, Alg. 3)")
    ax.legend(loc="upper left", fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


def _floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}"
        ) from None
    if not all(0.2 <= v <= 1.5 for v in values):
        raise argparse.ArgumentTypeError(f"ratios must be in [0.2, 1.5], got {text!r}")
    return values


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ratios", type=_floats, default=RATIOS)
    parser.add_argument("--springs", type=float, default=4.0, help="Nm/rad of the variants")
    parser.add_argument("--out", type=Path, default=Path("runs/strides"))
    parser.add_argument("--figure", type=Path, default=None)
    args = parser.parse_args(argv)
    from tqdm import tqdm

    cells = [(r, k) for r in args.ratios for k in KNEES]
    rows = [measure(r, k, args.springs) for r, k in tqdm(cells, desc="strides", unit="robot")]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "strides.json").write_text(json.dumps({"rows": rows}, indent=2))
    print("ratio  knee     longest S  SM there  SM at S=5cm  footprint (S >= 27.5 cm)")
    for r in rows:
        longest = "-" if r["longest_stride"] is None else f"{100 * r['longest_stride']:.0f} cm"
        there = "-" if r["margin_at_longest"] is None else f"{100 * r['margin_at_longest']:.2f}"
        at5 = "-" if r["margin_at_5cm"] is None else f"{100 * r['margin_at_5cm']:.2f}"
        reached = "yes" if r["reaches_footprint"] else "no"
        print(
            f"{r['ratio']:.2f}   {r['knee']:8s} {longest:>8s}  {there:>8s}  {at5:>11s}  {reached}"
        )
    if args.figure is not None:
        print(f"figure: {plot(rows, args.figure)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
