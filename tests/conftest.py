"""Fixtures for the cross-package tests: isolated ROS domains, no leftovers, shared runs."""

from __future__ import annotations

import itertools
import os
from pathlib import Path
from typing import Iterator

import psutil  # type: ignore[import-untyped]
import pytest

_domains = itertools.count(0)


@pytest.fixture
def domain_id() -> int:
    """A ROS_DOMAIN_ID no other test of this session (nor a default user graph) uses."""
    return 150 + (os.getpid() % 40 + next(_domains)) % 80


def _shm_segments() -> set[str]:
    """DDS (Fast DDS) segments; Python's own multiprocessing semaphores are its tracker's."""
    shm = Path('/dev/shm')
    return ({p.name for p in shm.iterdir() if 'fastrtps' in p.name} if shm.is_dir()
            else set())


@pytest.fixture
def no_leftovers() -> Iterator[None]:
    """Fail the test if it leaves a child process or a shared-memory segment behind."""
    before = _shm_segments()
    me = psutil.Process()
    # Helpers earlier tests left on purpose (multiprocessing's resource tracker) are not ours.
    existing = {p.pid for p in me.children(recursive=True)}
    yield
    children = [p for p in me.children(recursive=True) if p.pid not in existing
                and p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
    assert not children, f'processes left behind: {[p.cmdline()[:2] for p in children]}'
    # /dev/shm is machine-wide: other DDS programs (a user's graph) may add segments, so the
    # segment check is strict only where nothing else runs (CI sets SIMDAT_STRICT_SHM=1).
    if os.environ.get('SIMDAT_STRICT_SHM') == '1':
        new = sorted(_shm_segments() - before)
        assert not new, f'shared-memory segments left behind: {new}'


@pytest.fixture(scope='session')
def rav4_coast_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """tests/scenarios/rav4_coast.yaml (seed 3, in process, no IDS): the run folder of the
    simulated RAV4 that cruises, then coasts 23 s above its lock-up speed (recorded once)."""
    from simdat_supervisor import cli

    out = tmp_path_factory.mktemp('rav4_coast') / 'run'
    scenario = Path(__file__).resolve().parent / 'scenarios' / 'rav4_coast.yaml'
    assert cli.main(['run', '--scenario', str(scenario), '--mode', 'inprocess', '--seed', '3',
                     '--clients', 'brake,bus,powertrain,sensor', '--out', str(out),
                     '--quiet']) == 0
    return out
