"""Output folders are checked before the work that fills them, and their owners' processes
looked up: one helper for every command."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from policies.usage import UsageError


def check_folder(path: Path, what: str) -> None:
    """Create folder ``path`` if needed and make sure this process can create files in it;
    else :class:`~policies.usage.UsageError` naming ``what`` (an option, or "output folder")."""
    if path.exists() and not path.is_dir():
        raise UsageError(f"{what} {str(path)!r} is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UsageError(f"{what} {str(path)!r}: cannot create it ({err.strerror})") from None
    try:
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as err:
        raise UsageError(f"{what} {str(path)!r} is not writable ({err.strerror})") from None


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a lock's or a temporary folder's owner)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def listing(files: list[str], shown: int = 3) -> str:
    """The first ``shown`` of ``files``, and how many more: what a refusal names."""
    more = len(files) - shown
    return ", ".join(files[:shown]) + (f" and {more} more" if more > 0 else "")
