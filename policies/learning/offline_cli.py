"""``bert-crawl offline``: TD3+BC or IQL from Minari datasets (:mod:`policies.learning.offline`).

    bert-crawl offline --algo td3bc --dataset bert/crawl-crossing/expert-v0 \\
        bert/crawl-crossing/medium-v0 --history 3 --steps 50000 --out runs/td3bc

writes ``model.zip`` + ``model.json`` (``bert-crawl evaluate --policy runs/td3bc/model.zip``),
``offline.json`` (settings, data, fit time, the loss log) and ``offline.png`` (the losses and
the critics' Q against gradient steps). The env's time limit is the datasets' (their
``env_kwargs``), as ``bert-crawl imitate --dataset`` keeps it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

from bert_gym.wrappers import MAX_HISTORY
from policies.learning import offline
from policies.usage import EXIT_USAGE, UsageError, check_int
from policies.writable import check_folder

DEFAULT_HISTORY = 3  # observations seen, newest first (as BC's default)
DEFAULT_STEPS = 50_000  # gradient steps (about 12 ms each on one idle core, [256, 256])
DEFAULT_TIME_LIMIT = 120.0  # s, for datasets that do not record theirs

# command-line option -> DEFAULTS key, for the settings one may change
SETTINGS = {
    "--alpha": "alpha",
    "--expectile": "expectile",
    "--beta": "beta",
    "--gamma": "gamma",
    "--learning-rate": "learning_rate",
    "--batch-size": "batch_size",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``bert-crawl offline``."""
    parser.add_argument("--algo", choices=offline.ALGOS, default="td3bc", help="learner")
    parser.add_argument(
        "--dataset",
        nargs="+",
        required=True,
        help="Minari dataset ids (MINARI_DATASETS_PATH); every recorded step is a transition",
    )
    parser.add_argument(
        "--history",
        type=int,
        default=DEFAULT_HISTORY,
        help=f"observations the policy sees, newest first (default {DEFAULT_HISTORY})",
    )
    parser.add_argument(
        "--steps",
        type=int,
        default=DEFAULT_STEPS,
        help=f"gradient steps (default {DEFAULT_STEPS})",
    )
    for option, key in SETTINGS.items():
        kind = int if key == "batch_size" else float
        default = offline.DEFAULTS[key]
        parser.add_argument(option, type=kind, default=None, help=f"default {default}")
    parser.add_argument(
        "--critic-layer-norm",
        action="store_true",
        default=None,
        help="normalise each hidden layer of the critics (LayerNorm; keeps offline Q bounded)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="runs/offline", help="output folder")


def run(args: argparse.Namespace) -> int:
    """``bert-crawl offline``: fit, then write the model, offline.json and offline.png."""
    import torch

    torch.set_num_threads(1)  # small networks; threads would fight other jobs for the cores
    out = Path(args.out)
    overrides = {k: getattr(args, k) for k in SETTINGS.values() if getattr(args, k) is not None}
    if args.critic_layer_norm:
        overrides["critic_layer_norm"] = True
    try:
        history = check_int("--history", args.history, 1)
        if history > MAX_HISTORY:
            raise UsageError(f"--history must be in [1, {MAX_HISTORY}], got {history}")
        steps = check_int("--steps", args.steps, 1)
        offline.check_settings(args.algo, steps, overrides)
        check_folder(out, "--out")
        from policies.learning.collect import check_dataset_id

        for dataset_id in args.dataset:
            check_dataset_id(dataset_id)
        data, meta = offline.load_transitions(args.dataset, history)
    except (UsageError, ValueError, FileNotFoundError) as err:
        sys.stderr.write(f"bert-crawl offline: error: {err}\n")
        return EXIT_USAGE
    time_limit = float(meta.get("env_kwargs", {}).get("time_limit", DEFAULT_TIME_LIMIT))
    start = time.perf_counter()
    model, log = offline.fit_offline(
        data,
        algo=args.algo,
        steps=steps,
        seed=args.seed,
        time_limit=time_limit,
        history=history,
        progress=True,
        **overrides,
    )
    seconds = time.perf_counter() - start
    path = offline.save_offline(model, out / "model")
    record: dict[str, Any] = {
        "algo": args.algo,
        "datasets": list(args.dataset),
        "samples": len(data),
        "history": history,
        "steps": steps,
        "seed": args.seed,
        "settings": model.offline_settings,
        "fit_seconds": round(seconds, 1),
        "log": dataclasses.asdict(log),
    }
    (out / "offline.json").write_text(json.dumps(_finite(record), indent=1))
    plot_log(log, args.algo, out / "offline.png")
    print(
        f"{args.algo}: {steps} steps on {len(data)} transitions in {seconds:.0f} s; "
        f"final critic loss {log.critic_loss[-1]:.4g}, actor loss {log.actor_loss[-1]:.4g}, "
        f"Q {log.q_mean[-1]:.3g}"
    )
    print(f"model: {path}  (bert-crawl evaluate --policy {path})")
    return 0


def _finite(value: Any) -> Any:
    """``value`` with every NaN float replaced by None (JSON has no NaN)."""
    if isinstance(value, float):
        return None if value != value else value
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def plot_log(log: offline.FitLog, algo: str, path: Path) -> Path:
    """The critics' loss, the actor's loss and the mean Q of the data's actions against the
    gradient step (PNG)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 3))
    FigureCanvasAgg(fig)
    panels = (
        ("critic_loss", "critic loss (TD error^2)"),
        ("actor_loss", "actor loss"),
        ("q_mean", "mean Q(s, a) of the data"),
    )
    for i, (name, label) in enumerate(panels, start=1):
        ax = fig.add_subplot(1, 3, i)
        ax.plot(log.steps, getattr(log, name))
        ax.set(xlabel="gradient step", ylabel=label, title=f"{algo}: {label}")
        if name == "critic_loss":
            ax.set_yscale("log")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path
