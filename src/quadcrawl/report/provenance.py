"""Which code and which mode made a result, and whether a stored result is still fresh.

The rule: a stored result is fresh, and the report reuses it, when its ``provenance.json`` matches the present
one on every key of :func:`provenance` (the hash of the package's sources, the mode: ``quick`` or ``full``, the
``QUADCRAWL_FULL_EXPERIMENTS`` switch, MuJoCo's version, and the item's own settings such as a shortened
duration) and every file it lists still exists. The hash covers every file of the installed ``quadcrawl``
package except the report's templates and renderer, which shape the page and not the numbers. ``git describe``
is recorded beside it for the reader; it is not part of the rule (an uncommitted change alters the hash but
not the description).
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
from functools import lru_cache
from pathlib import Path
from typing import Any

__all__ = [
    "PROVENANCE_FILE",
    "code_hash",
    "full_experiments_switch",
    "git_describe",
    "is_fresh",
    "provenance",
    "stored_provenance",
    "write_provenance",
]

PROVENANCE_FILE = "provenance.json"
_PACKAGE = Path(__file__).resolve().parents[1]  # src/quadcrawl
_NOT_HASHED = ("report/templates/", "report/render.py")  # the page's look, not the results
_VOLATILE = ("made_at", "wall_s", "git")  # recorded, not compared


@lru_cache(maxsize=1)
def code_hash() -> str:
    """SHA-256 (first 16 hex digits) over the relative paths and contents of the package's source files."""
    h = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*")):
        rel = path.relative_to(_PACKAGE).as_posix()
        if not path.is_file() or "__pycache__" in rel or path.suffix in (".pyc", ".pyo"):
            continue
        if rel.startswith(_NOT_HASHED):
            continue
        h.update(rel.encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


@lru_cache(maxsize=1)
def git_describe() -> str | None:
    """``git describe --always --dirty`` of the checkout holding the package, None outside a git checkout."""
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--tags"],
            cwd=_PACKAGE,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def full_experiments_switch() -> bool:
    """Whether ``QUADCRAWL_FULL_EXPERIMENTS`` selects the experiments' full sets (read as the modules do)."""
    return os.environ.get("QUADCRAWL_FULL_EXPERIMENTS", "") not in ("", "0")


def provenance(quick: bool, **settings: Any) -> dict[str, Any]:
    """The keys a fresh result must match: code hash, mode, the full-experiments switch, MuJoCo's version and
    the item's ``settings`` (JSON values)."""
    import mujoco

    return {
        "code": code_hash(),
        "mode": "quick" if quick else "full",
        "full_experiments": full_experiments_switch(),
        "mujoco": mujoco.__version__,
        **settings,
    }


def write_provenance(folder: Path, expected: dict[str, Any], wall_s: float, made_at: str) -> None:
    """Record ``expected`` (with the wall time, the date and ``git describe``) in ``folder/provenance.json``;
    written last, after the result's own files, so an interrupted item is never taken for fresh."""
    data = {**expected, "git": git_describe(), "wall_s": round(wall_s, 2), "made_at": made_at}
    (folder / PROVENANCE_FILE).write_text(json.dumps(data, indent=2) + "\n")


def stored_provenance(folder: Path) -> dict[str, Any] | None:
    """The provenance stored in ``folder``, None when there is none or it is unreadable."""
    try:
        data = json.loads((folder / PROVENANCE_FILE).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def is_fresh(folder: Path, expected: dict[str, Any], files: list[Path]) -> bool:
    """Whether ``folder`` holds a result made under ``expected`` (every non-volatile key equal) whose
    ``files`` all exist."""
    stored = stored_provenance(folder)
    if stored is None:
        return False
    if {k: v for k, v in stored.items() if k not in _VOLATILE} != expected:
        return False
    return all(Path(f).is_file() for f in files)
