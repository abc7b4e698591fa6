"""What the one-walk benchmarks (``slip.py``, ``unload_margin.py``) share: their command line
(``--param KEY=VALUE`` overrides of the expert, ``--out`` for the figure) and saving a figure."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt

from policies.saved import parse_policy_params
from policies.usage import UsageError


def parse(
    description: str, default_out: str, argv: list[str] | None
) -> tuple[dict[str, Any], Path]:
    """The expert's keywords (``--param``, VALUE as JSON) and the figure's path (``--out``);
    a bad ``--param`` exits with the parser's usage error (status 2)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument(
        "--param", action="append", metavar="KEY=VALUE", help="a keyword of the expert"
    )
    parser.add_argument("--out", type=Path, default=Path(default_out))
    args = parser.parse_args(argv)
    try:
        params = parse_policy_params(args.param)
    except UsageError as err:
        parser.error(str(err))  # exits
    return params, args.out


def save(fig: plt.Figure, out: Path) -> None:
    """Lay ``fig`` out, write it to ``out`` (its folder made) and close it."""
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
