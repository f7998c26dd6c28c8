"""What several bench scripts share: the repository root and the shared real-data folder."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def shared_data(name: str = 'road') -> Path:
    """``../shared/data/<name>`` beside the repository, or beside any folder above it (a git
    worktree such as /work/wt/NAME finds /work/shared); the repository's own when none has it
    (the caller reports the data as absent)."""
    for parent in (ROOT, *ROOT.parents):
        candidate = parent.parent / 'shared' / 'data' / name
        if candidate.is_dir():
            return candidate
    return ROOT.parent / 'shared' / 'data' / name
