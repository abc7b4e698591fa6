"""Workspace analysis: the largest stability margin Bert's crawl can keep at every lift-off.

From the kinematics and the joint limits alone (thesis §4.3, Tab. 4.1, Alg. 3), for each step
length and body height, the gait of :func:`policies.crawl.planner.simulate_gait` is run on flat
ground for several cycles and the largest ``SM_threshold`` that stays feasible at every
lift-off is found by bisection. The controller's defaults (``GaitParams.step_length``,
``sm_threshold``) come from this map::

    python -m policies.crawl.workspace --out docs/img/workspace.png
    python -m policies.crawl.workspace --robot '{"knee": "outside"}' --out /tmp/ws.png

``--robot`` takes what ``BertCrawl-v0``'s ``robot=`` takes (a preset name or a JSON dict of
:class:`bert_gym.robot.Robot` fields); the map is then that robot's (its legs, shoulders, knees
and masses; the joint limits are Tab. 4.1's).

Trunk roll is not used: with planar legs and sticking feet it moves the CoG sideways by
``z_b sin(roll)`` but also loads the roll mode that the planning probe found lightly damped
(~0.4 Hz); the x-only gait already reaches the thesis' 3 cm (docs/thesis-notes.md).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from bert_gym import robot as bert
from policies.crawl import planner

MIDDLE = None  # body-height policy "middle of Alg. 3's band" (the thesis' choice)


def max_margin(
    step_length: float,
    body_height: float | None = MIDDLE,
    cycles: int = 6,
    upper: float = 0.08,
    tolerance: float = 2e-4,
    robot: bert.Robot = bert.THESIS,
) -> float:
    """Largest SM threshold (m) feasible at every lift-off of ``cycles`` gait cycles, or NaN.

    Feasibility is not monotonic in the threshold (a smaller margin moves the CoG less, which
    can put Alg. 3's band elsewhere), so a coarse scan from ``upper`` down finds the largest
    feasible 5 mm level first, and bisection refines above it. The gait is ``robot``'s.
    """

    def feasible(threshold: float) -> bool:
        steps = planner.simulate_gait(step_length, threshold, body_height, cycles, robot=robot)
        return steps is not None

    coarse = 0.005
    levels = np.arange(upper, -1e-12, -coarse)
    found = next((float(v) for v in levels if feasible(float(v))), None)
    if found is None:
        return float("nan")
    lo, hi = found, min(found + coarse, upper)
    if feasible(hi):
        return hi
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        if not feasible(mid):
            hi = mid
        else:
            lo = mid
    return lo


# m, how far behind the same-side front foot's centre the rear foot lands in the optimal crawl of
# the thesis' reference [1] (McGhee and Frank 1968, ch. 4.2: "each rear foot placed in the exact
# footprint of the foot ahead of it"): two 1 cm foot radii and 5 mm between the feet
FOOTPRINT_GAP = 0.025
_STRIDE_STEP = 0.01  # m, the strides :func:`longest_stride` tries
_MARGIN_LEVELS = np.arange(0.0, 0.0801, 0.0025)  # m, the margins it tries at each stride


def footprint_stride(robot: bert.Robot = bert.THESIS, gap: float = FOOTPRINT_GAP) -> float:
    """The stride S (m) at which :func:`policies.crawl.planner.simulate_gait` lands each rear
    foot ``gap`` m behind the same-side front foot, i.e. [1]'s optimal crawl: every foot steps S
    per cycle from the rectangular stance under the shoulders, the rear foot just before the
    front one (Rr-Fr, Rl-Fl, §4.2), so the two stand ``body_length - S`` apart after the rear
    step."""
    if not 0.0 <= gap < robot.body_length:
        raise ValueError(f"gap must be in [0, {robot.body_length}) m, got {gap!r}")
    return robot.body_length - gap


def stride_margins(
    step_length: float, robot: bert.Robot = bert.THESIS, cycles: int = 4
) -> list[float]:
    """The SM thresholds (m, 2.5 mm levels up to 8 cm) at which the periodic gait of stride
    ``step_length`` (m) is feasible for ``robot`` (kinematics, Tab. 4.1 and Alg. 3 alone)."""
    return [
        float(sm)
        for sm in _MARGIN_LEVELS
        if planner.simulate_gait(step_length, float(sm), cycles=cycles, robot=robot) is not None
    ]


def longest_stride(
    robot: bert.Robot = bert.THESIS, upper: float | None = None, cycles: int = 4
) -> tuple[float, float] | None:
    """The longest stride S (m, 1 cm steps, up to ``upper``, default the body length) with a
    feasible periodic gait, and the largest SM threshold (m) feasible at it; None if none is."""
    top = robot.body_length if upper is None else upper
    best = None
    for step in np.arange(_STRIDE_STEP, top + 1e-9, _STRIDE_STEP):
        margins = stride_margins(round(float(step), 4), robot, cycles)
        if margins:
            best = (round(float(step), 4), max(margins))
    return best


def margin_map(
    step_lengths: Sequence[float],
    body_heights: Sequence[float | None],
    cycles: int = 6,
    progress: bool = True,
    robot: bert.Robot = bert.THESIS,
) -> np.ndarray:
    """``max_margin`` of ``robot`` over a grid: shape (len(body_heights), len(step_lengths)),
    m."""
    cells = [(i, j) for i in range(len(body_heights)) for j in range(len(step_lengths))]
    out = np.full((len(body_heights), len(step_lengths)), np.nan)
    iterator = cells
    if progress:
        from tqdm import tqdm

        iterator = tqdm(cells, desc="workspace", unit="cell")
    for i, j in iterator:
        out[i, j] = max_margin(step_lengths[j], body_heights[i], cycles, robot=robot)
    return out


def plot(
    step_lengths: Sequence[float],
    body_heights: Sequence[float | None],
    margins: np.ndarray,
    path: Path | str,
    chosen: tuple[float, float] | None = None,
) -> Path:
    """Heat map of the margins (cm) with the controller's choice marked; writes a PNG."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    labels = ["Alg. 3 middle" if h is None else f"{100 * h:.1f}" for h in body_heights]
    image = ax.imshow(100 * margins, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(step_lengths)), [f"{100 * s:.1f}" for s in step_lengths])
    ax.set_yticks(range(len(body_heights)), labels)
    ax.set_xlabel("step length S (cm)")
    ax.set_ylabel("body height z_b (cm)")
    ax.set_title("Largest stability margin kept at every lift-off (cm), flat ground")
    for i in range(margins.shape[0]):
        for j in range(margins.shape[1]):
            v = margins[i, j]
            ax.text(
                j,
                i,
                "-" if np.isnan(v) else f"{100 * v:.1f}",
                ha="center",
                va="center",
                color="white",
                fontsize=8,
            )
    if chosen is not None:
        j = int(np.argmin(np.abs(np.asarray(step_lengths) - chosen[0])))
        i = body_heights.index(None) if chosen[1] is None else 0
        ax.add_patch(_rectangle(j, i))
    fig.colorbar(image, ax=ax, label="SM (cm)")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


def _rectangle(j: int, i: int):
    from matplotlib.patches import Rectangle

    return Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="red", linewidth=2)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/img/workspace.png", help="PNG to write")
    parser.add_argument("--json", default=None, help="also write the map as JSON")
    parser.add_argument("--cycles", type=int, default=6, help="gait cycles per evaluation")
    parser.add_argument(
        "--robot",
        default=None,
        help="the robot: a preset name (thesis, hardware_2023) or a JSON dict of Robot fields, "
        "as BertCrawl-v0's robot= (default: the thesis' Bert)",
    )
    args = parser.parse_args(argv)
    from policies.crawl.gait import GaitParams

    try:
        robot = bert.resolve(_robot_argument(args.robot))
    except ValueError as err:
        parser.error(str(err))
    defaults = GaitParams()
    steps = [0.02, 0.03, 0.04, 0.05, 0.06, 0.07]
    heights: list[float | None] = [MIDDLE, 0.125, 0.13, 0.135, 0.14, 0.145, 0.15]
    margins = margin_map(steps, heights, cycles=args.cycles, robot=robot)
    plot(steps, heights, margins, args.out, chosen=(defaults.step_length, MIDDLE))
    print(f"wrote {args.out}")
    for h, row in zip(heights, margins, strict=True):
        label = "middle" if h is None else f"{h:.3f}"
        print(f"{label:>8}  " + "  ".join(f"{100 * v:5.2f}" for v in row))
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {"step_lengths": steps, "body_heights": heights, "margins": margins.tolist()},
                indent=1,
            )
        )
    return 0


def _robot_argument(text: str | None) -> str | dict | None:
    """``--robot``'s text as ``robot=`` takes it: None, a preset name, or a JSON dict."""
    if text is None or not text.lstrip().startswith("{"):
        return text
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"--robot is not valid JSON: {err}") from None


if __name__ == "__main__":
    raise SystemExit(main())
