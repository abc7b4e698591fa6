"""The output folder of ``bert-crawl evaluate``: what an earlier run left there, read without
touching it, and the folder made ready only once the new run can start.

``--out`` holds ``run.json`` (the configuration) and ``episodes.jsonl`` (one record a line, in
arrival order, each appended and fsynced as its episode finishes). ``--resume`` keeps the
records of a run with the same configuration and runs the others. A record torn by a kill
(the last line, without its newline, not valid JSON) is dropped and its episode runs again;
anything else that is not a record of this run (a truncated ``run.json``, a foreign or broken
line anywhere else) is a :class:`~policies.usage.UsageError` naming the file and the line, and
the folder is left as it was.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

from policies.evaluation import outdir
from policies.evaluation.records import episode_seed
from policies.evaluation.report import write_json
from policies.evaluation.schema import STATUSES, SUMMARY_SCHEMA
from policies.usage import UsageError

EPISODES_FILE = "episodes.jsonl"  # one JSON record per finished episode, in arrival order
RUN_FILE = "run.json"  # the run's configuration, checked by --resume
SUMMARY_FILE = "summary.json"  # aggregates and records, rewritten as the run goes on
RECORD_KEYS: tuple[str, ...] = tuple(SUMMARY_SCHEMA["properties"]["episodes"]["items"]["required"])
_FIX = "repair or delete it, or run without --resume"


@dataclasses.dataclass
class Earlier:
    """What ``--resume`` keeps of an earlier run."""

    records: list[dict[str, Any]]
    rewrite: bool = False  # episodes.jsonl needs rewriting (a torn last line, duplicates)


def check_out(out: Path) -> None:
    """Refuse an ``--out`` that cannot be a folder, before any work (nothing is created)."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"output folder {str(out)!r} is a file")


def read_earlier(out: Path, config: dict[str, Any], specs: list[dict[str, Any]]) -> Earlier:
    """The records an earlier run with configuration ``config`` left in ``out`` (read-only)."""
    run_file, jsonl = out / RUN_FILE, out / EPISODES_FILE
    if not run_file.is_file():
        if jsonl.is_file() and jsonl.stat().st_size > 0:
            raise UsageError(
                f"--resume: {jsonl} has records but there is no {RUN_FILE} to tell which run "
                "they belong to; use another --out or run without --resume"
            )
        return Earlier([])
    previous = _load_json(run_file)
    if not isinstance(previous, dict):
        raise UsageError(
            f"{run_file}: not a run configuration (a JSON object), got {type(previous).__name__}"
            f"; {_FIX}"
        )
    if previous != config:
        changed = sorted(k for k in config if previous.get(k) != config[k])
        raise UsageError(
            f"--resume: {out} holds a run with other settings ({', '.join(changed)}); "
            "use the same arguments or another --out"
        )
    if not jsonl.is_file():
        return Earlier([])
    text = _read_text(jsonl, "episode records")
    lines = text.split("\n")
    if lines[-1] == "":  # the file ends with a newline: no unterminated last line
        lines.pop()
    records: dict[tuple[int, int], dict[str, Any]] = {}
    rewrite = False
    for number, line in enumerate(lines, start=1):
        unterminated = number == len(lines) and not text.endswith("\n")
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as err:
            if unterminated:  # what a kill during the append leaves: the episode runs again
                rewrite = True
                continue
            raise UsageError(
                f"{jsonl}, line {number}: not a JSON record ({err.msg}); {_FIX}"
            ) from None
        problem = _record_problem(rec, config, specs)
        if problem is not None:
            raise UsageError(f"{jsonl}, line {number}: {problem}; {_FIX}")
        key = (rec["terrain_index"], rec["episode"])
        rewrite = rewrite or unterminated or key in records
        records[key] = rec
    return Earlier(list(records.values()), rewrite)


def prepare_out(out: Path, config: dict[str, Any], earlier: Earlier | None) -> None:
    """Make ``out`` (which exists, locked and checked) ready for the run: a fresh run
    (``earlier`` None) starts an empty ``episodes.jsonl``, a resumed one rewrites it without a
    torn line (atomically). Writes ``run.json``; the files are entered in the manifest."""
    jsonl = out / EPISODES_FILE
    outdir.record(out, out / RUN_FILE, jsonl, out / SUMMARY_FILE)
    if earlier is None:
        jsonl.write_text("")
    elif earlier.rewrite:
        tmp = jsonl.with_suffix(jsonl.suffix + ".tmp")
        with open(tmp, "w") as f:
            f.write("".join(json.dumps(r, allow_nan=False) + "\n" for r in earlier.records))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, jsonl)  # a kill now leaves the old file or the new one, never half
    write_json(out / RUN_FILE, config)
    (out / "trajectories").mkdir(exist_ok=True)


def _read_text(path: Path, what: str) -> str:
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise UsageError(f"{path}: cannot read {what} ({err}); {_FIX}") from None


def _load_json(path: Path) -> Any:
    try:
        return json.loads(_read_text(path, "a run configuration"))
    except json.JSONDecodeError as err:
        raise UsageError(
            f"{path}, line {err.lineno}: not valid JSON ({err.msg}, column {err.colno}); {_FIX}"
        ) from None


def _record_problem(rec: Any, config: dict[str, Any], specs: list[dict[str, Any]]) -> str | None:
    """Why ``rec`` is not a record of the run ``config`` over ``specs`` (None if it is)."""
    if not isinstance(rec, dict):
        return f"not an episode record (a JSON object), got {type(rec).__name__}"
    missing = [k for k in RECORD_KEYS if k not in rec]
    if missing:
        more = f" and {len(missing) - 3} more" if len(missing) > 3 else ""
        return f"not an episode record: no {', '.join(missing[:3])}{more}"
    ti, ep = rec["terrain_index"], rec["episode"]
    for name, value, n in (("terrain_index", ti, len(specs)), ("episode", ep, config["episodes"])):
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < n:
            return f"{name} {value!r} is not in this run's range [0, {n})"
    if rec["terrain"] != specs[ti]["name"]:
        name = specs[ti]["name"]
        return f"terrain {rec['terrain']!r} is not this suite's terrain {ti} ({name!r})"
    expected = episode_seed(config["seed"], ti, ep)
    if rec["seed"] != expected:
        return f"seed {rec['seed']!r} is not this run's seed {expected} of episode {ti}:{ep}"
    if rec["status"] not in STATUSES:
        return f"status {rec['status']!r} is not one of {STATUSES}"
    return None
