"""Extra load ECU nodes (ecu_<x>) in the lockstep graph: real processes, DDS, step services.

Three ``ros2 run simdat_supervisor ecu`` nodes beside the default clients (8 client nodes):
the lockstep recording is the in-process recording, byte for byte.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from graph_helpers import config, mcap_path, run_graph, run_local

from simdat_supervisor.recording.manifest import read_manifest
from simdat_supervisor.run.clients import DEFAULT_CLIENTS

pytestmark = pytest.mark.usefixtures('no_leftovers')


def test_lockstep_with_extra_ecu_nodes_equals_inprocess(tmp_path: Path, domain_id: int) -> None:
    cfg = config(tmp_path / 'graph', clients=DEFAULT_CLIENTS + ('ecu_1', 'ecu_2', 'ecu_3'))
    run_graph(cfg, domain_id)
    local = run_local(replace(cfg, output_dir=tmp_path / 'local'))
    graph = read_manifest(tmp_path / 'graph')
    assert {'/simdat/ecu_1/state', '/simdat/ecu_2/state', '/simdat/ecu_3/state'} <= set(
        graph['streams'])
    assert graph['streams'] == read_manifest(Path(local['run_dir']))['streams']
    assert mcap_path(tmp_path / 'graph').read_bytes() == \
        mcap_path(Path(local['run_dir'])).read_bytes()
