"""Pictures of terrains: a top-down colour map and a side profile along y = 0, as PNG files.

matplotlib is imported inside the functions and drawn through its Agg canvas directly (no pyplot),
so importing ``terrains`` stays cheap and a user's interactive backend is left alone.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Final

from terrains import heightmap as hm
from terrains.generators import from_spec
from terrains.heightmap import HeightMap
from terrains.suites import suite

PANEL_WIDTH: Final[float] = 9.0  # in, width of one terrain's drawing
_MAP_LEFT: Final[float] = 0.08  # fractions of a panel's width: map axes left edge, width
_MAP_WIDTH: Final[float] = 0.78
_BAR_GAP: Final[float] = 0.015  # colour bar: gap to the map, width
_BAR_WIDTH: Final[float] = 0.02
_PROFILE_HEIGHT: Final[float] = 1.2  # in, height of the side-profile axes
_TITLE_SPACE: Final[float] = 0.45  # in above the map, 0.5 in below each axes for labels
_LABEL_SPACE: Final[float] = 0.5
_DPI: Final[int] = 100  # pixels per inch of the PNG


def _panel_height(terrain: HeightMap) -> float:
    """Height of one panel, in, so that the map is drawn at equal scale in x and y."""
    map_height = (
        PANEL_WIDTH * _MAP_WIDTH * (terrain.y_max - terrain.y_min) / (terrain.x_max - terrain.x_min)
    )
    return _TITLE_SPACE + map_height + _LABEL_SPACE + _PROFILE_HEIGHT + _LABEL_SPACE


def _as_map(terrain: HeightMap | Mapping[str, Any]) -> tuple[HeightMap, str]:
    """The height map and a default title for a HeightMap or a spec dict."""
    if isinstance(terrain, HeightMap):
        return terrain, "terrain"
    heights = from_spec(terrain)
    params = ", ".join(f"{k}={v}" for k, v in terrain.items() if k not in ("name", "kind"))
    described = f"{terrain['kind']}: {params}" if params else terrain["kind"]
    return heights, f"{terrain['name']} ({described})" if "name" in terrain else described


def _draw(fig: Any, terrain: HeightMap, title: str, left: float, top: float, width: float) -> None:
    """Draw one terrain panel into ``fig``; ``left``, ``top``, ``width`` in inches."""
    from matplotlib.patches import Rectangle

    fig_w, fig_h = fig.get_size_inches()
    map_h = width * _MAP_WIDTH * (terrain.y_max - terrain.y_min) / (terrain.x_max - terrain.x_min)
    x0 = left + width * _MAP_LEFT
    map_bottom = top - _TITLE_SPACE - map_h
    profile_bottom = map_bottom - _LABEL_SPACE - _PROFILE_HEIGHT

    def rect(x: float, y: float, w: float, h: float) -> list[float]:
        return [x / fig_w, y / fig_h, w / fig_w, h / fig_h]

    heights_cm = terrain.heights * 100.0
    low, high = min(float(heights_cm.min()), 0.0), max(float(heights_cm.max()), 0.0)
    if high - low < 0.1:  # flat: show a +-0.5 mm scale rather than a degenerate one
        low, high = low - 0.05, high + 0.05

    ax_map = fig.add_axes(rect(x0, map_bottom, width * _MAP_WIDTH, map_h))
    image = ax_map.imshow(
        heights_cm,
        origin="lower",  # row 0 is the smallest y
        extent=terrain.extent,
        cmap="viridis",
        vmin=low,
        vmax=high,
        interpolation="nearest",
        aspect="auto",  # the axes already have the map's proportions
    )
    pad = Rectangle(
        (-hm.PAD_X, -hm.PAD_Y), 2 * hm.PAD_X, 2 * hm.PAD_Y, fill=False, ec="white", ls="--", lw=1.2
    )
    ax_map.add_patch(pad)
    ax_map.axhline(0.0, color="white", lw=0.6, alpha=0.6)
    ax_map.set_title(title, fontsize=10)
    ax_map.set_ylabel("y [m]")
    ax_map.tick_params(labelbottom=False)
    ax_bar = fig.add_axes(
        rect(x0 + width * (_MAP_WIDTH + _BAR_GAP), map_bottom, width * _BAR_WIDTH, map_h)
    )
    fig.colorbar(image, cax=ax_bar, label="height [cm]")

    ax_profile = fig.add_axes(rect(x0, profile_bottom, width * _MAP_WIDTH, _PROFILE_HEIGHT))
    ax_profile.plot(terrain.xs, terrain.height_at(terrain.xs, 0.0) * 100.0, color="k", lw=1.0)
    ax_profile.axvspan(-hm.PAD_X, hm.PAD_X, color="0.88")
    ax_profile.set_xlim(terrain.x_min, terrain.x_max)
    margin = 0.1 * (high - low)
    ax_profile.set_ylim(low - margin, high + margin)
    ax_profile.set_xlabel("x [m]")
    ax_profile.set_ylabel("z at y=0 [cm]")
    ax_profile.text(0.0, high + 0.5 * margin, "start pad", ha="center", va="center", fontsize=7)
    ax_profile.grid(True, lw=0.3)


def _save(panels: list[tuple[HeightMap, str]], path: str | Path, columns: int) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    rows = math.ceil(len(panels) / columns)
    panel_h = max(_panel_height(terrain) for terrain, _ in panels)
    fig = Figure(figsize=(PANEL_WIDTH * columns, panel_h * rows), dpi=_DPI)
    FigureCanvasAgg(fig)
    for index, (terrain, title) in enumerate(panels):
        row, column = divmod(index, columns)
        _draw(fig, terrain, title, PANEL_WIDTH * column, panel_h * (rows - row), PANEL_WIDTH)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png")
    return path


def render_image(
    terrain: HeightMap | Mapping[str, Any], path: str | Path, *, title: str | None = None
) -> Path:
    """Write a PNG of ``terrain`` (a HeightMap or a spec dict) to ``path``; returns the path.

    Top: the height map seen from above (colour in cm, axes in m, x forward), with the start pad
    outlined (dashed) and the line y = 0 marked. Bottom: the height profile along y = 0, in cm.
    """
    heights, default_title = _as_map(terrain)
    return _save([(heights, title if title is not None else default_title)], path, columns=1)


def render_suite(name: str, path: str | Path, *, columns: int = 2) -> Path:
    """Write one PNG with every terrain of suite ``name``, ``columns`` panels per row."""
    entries = suite(name)
    if not isinstance(columns, int) or columns < 1:
        raise ValueError(f"render_suite: columns must be an integer in [1, inf), got {columns!r}")
    return _save([_as_map(entry) for entry in entries], path, columns=min(columns, len(entries)))
