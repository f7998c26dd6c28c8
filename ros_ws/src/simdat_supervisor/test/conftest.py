"""Fixtures of the recording tests: one shared reference run (read-only)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from recording_helpers import record, write_scenario  # noqa: E402


@pytest.fixture(scope='session')
def scenario(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_scenario(tmp_path_factory.mktemp('scenario'))


@pytest.fixture(scope='session')
def reference_run(tmp_path_factory: pytest.TempPathFactory, scenario: Path) -> Path:
    """A 5 s in-process run (250 ticks); tests must not modify it (copy it first)."""
    out = tmp_path_factory.mktemp('reference') / 'run'
    record(scenario, out)
    return out
