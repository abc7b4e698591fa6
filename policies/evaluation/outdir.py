"""Whose files are in ``bert-crawl evaluate``'s ``--out``: a manifest of what the tool wrote, and
a lock so that one run at a time writes there.

**Manifest.** Every file the evaluation writes into ``--out`` is recorded, as a path relative to
the folder, one a line, in ``manifest.txt`` (appended as the file is first written). A fresh run
(no ``--resume``) into a folder that holds anything is refused, naming what is there, unless
``overwrite``: then the files of the manifest are removed, and nothing else. Files the tool did
not write (a user's ``plots/figure1_final.png``) are never removed; :func:`clear_earlier`
returns them so that the command line can say what was kept.

**Lock.** ``.evaluate.lock`` holds the pid of the run writing the folder, created with
``O_CREAT | O_EXCL`` (one process wins). A second run is refused naming that pid; a lock whose
process is gone (a kill, a power loss) is taken over, with a message.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from pathlib import Path

from policies.usage import UsageError
from policies.writable import listing, process_alive

MANIFEST_FILE = "manifest.txt"  # the files this tool wrote in --out, one relative path a line
LOCK_FILE = ".evaluate.lock"  # the pid of the run that writes --out
RUNNING_DIR = ".running"  # the process pool's markers of running episodes (backends.processes)
_OWN = (MANIFEST_FILE, LOCK_FILE)  # never listed in the manifest, never foreign


def contents(out: Path) -> list[str]:
    """Every file under ``out`` (relative paths, sorted), the lock and the pool's markers left
    out; empty for a folder that does not exist."""
    if not out.is_dir():
        return []
    found = []
    for path in out.rglob("*"):
        rel = path.relative_to(out).as_posix()
        if rel in _OWN or rel.split("/")[0] == RUNNING_DIR or path.is_dir():
            continue
        found.append(rel)
    return sorted(found)


def read_manifest(out: Path) -> set[str]:
    """The files the manifest of ``out`` says this tool wrote (none if there is no manifest)."""
    try:
        text = (out / MANIFEST_FILE).read_text()
    except (OSError, UnicodeDecodeError):
        return set()
    return {line for line in text.split("\n") if _inside(line)}


def record(out: Path, *paths: Path) -> None:
    """Add ``paths`` (inside ``out``) to the manifest (before they are written: a kill between
    the two leaves a listed file that is missing, never a written file that is not listed)."""
    rels = [p.relative_to(out).as_posix() for p in paths]
    with open(out / MANIFEST_FILE, "a") as f:
        f.write("".join(rel + "\n" for rel in rels))


def check_fresh(out: Path, overwrite: bool) -> None:
    """Refuse a fresh run into a folder that holds files, unless ``overwrite``: the earlier
    run's (``--resume`` continues it) or anyone else's (which ``overwrite`` keeps)."""
    if overwrite:
        return
    found = contents(out)
    if not found:
        return
    ours = read_manifest(out)
    foreign = [f for f in found if f not in ours]
    if not foreign:
        raise UsageError(
            f"output folder {str(out)!r} holds an earlier evaluation ({len(found)} files); "
            "--resume continues it, --overwrite replaces it, or use another --out"
        )
    raise UsageError(
        f"output folder {str(out)!r} holds {len(foreign)} files that bert-crawl evaluate did not "
        f"write ({listing(foreign)}); use another --out, or --overwrite to write beside them "
        "(they are kept)"
    )


def clear_earlier(out: Path) -> list[str]:
    """Remove the files of the manifest of ``out`` and the manifest itself, then folders left
    empty by that; returns the files kept (those the tool did not write)."""
    ours = read_manifest(out)
    for rel in sorted(ours):
        with contextlib.suppress(FileNotFoundError, IsADirectoryError):
            (out / rel).unlink()
    for rel in sorted({str(Path(r).parent) for r in ours if "/" in r}, reverse=True):
        with contextlib.suppress(OSError):  # not empty: someone else's files are in it
            (out / rel).rmdir()
    (out / MANIFEST_FILE).unlink(missing_ok=True)
    return contents(out)


def _inside(rel: str) -> bool:
    """``rel`` is a relative path that stays inside the folder (a manifest line to trust)."""
    parts = Path(rel).parts
    return bool(rel) and not Path(rel).is_absolute() and ".." not in parts


def _lock_holder(lock: Path) -> int | None:
    """The pid in ``lock`` (None if it cannot be read as one)."""
    try:
        text = lock.read_text().strip()
    except (OSError, UnicodeDecodeError):
        return None
    return int(text) if text.isdigit() else None


@contextlib.contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold ``out``'s lock for the ``with`` block (``out`` must exist): UsageError if a live
    process holds it; a dead process's lock is taken over, with a message on stderr."""
    lock = out / LOCK_FILE
    for _ in range(2):  # a second try after removing a stale lock
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            pid = _lock_holder(lock)
            if pid is not None and pid != os.getpid() and process_alive(pid):
                raise UsageError(
                    f"output folder {str(out)!r} is in use by another bert-crawl evaluate "
                    f"(pid {pid}, lock {LOCK_FILE}); wait for it or use another --out"
                ) from None
            print(
                f"bert-crawl evaluate: taking over the stale lock of {str(out)!r} "
                f"(pid {pid if pid is not None else '?'} is gone)",
                file=sys.stderr,
            )
            lock.unlink(missing_ok=True)
            continue
        with os.fdopen(fd, "w") as f:
            f.write(f"{os.getpid()}\n")
        break
    else:  # pragma: no cover - another process took the stale lock between our two tries
        raise UsageError(f"output folder {str(out)!r} is in use by another bert-crawl evaluate")
    try:
        yield
    finally:
        if _lock_holder(lock) == os.getpid():
            lock.unlink(missing_ok=True)
