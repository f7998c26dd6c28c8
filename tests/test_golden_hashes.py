"""Golden recordings: the bytes a scenario and seed produce, pinned.

A change that alters these on purpose (a model change) re-pins them in its own commit and says
why; anything else that moves them is a regression in determinism or in the recorder.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from simdat_supervisor import cli

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / 'ros_ws/src/simdat_ids/simdat_ids/config/scenarios'

# Simulated seconds per scenario: each run reaches into its attack (demo from 8 s, the others
# from 10 s), so the attacker, the IDS and the bus under attack are pinned too.
DURATION_S = {'short_kinematic': 4.0, 'demo': 10.0, 'ghost_target': 11.0, 'flooding': 11.0,
              'secoc_replay': 11.0}
# scenario file -> (sha256 of recording_0.mcap, sha256 of the manifest's artifact table), both
# truncated to 16 hex digits; seed 7, DURATION_S simulated, --mode inprocess.
GOLDEN = {
    ROOT / 'tests/scenarios/short_kinematic.yaml': ('3883ecbfa72a503e', '3ca9305a3b1c638f'),
    SCENARIOS / 'demo.yaml': ('368fe07e2458f04e', 'ed22456e22833bff'),
    SCENARIOS / 'ghost_target.yaml': ('85a4a7c0ac9d98a6', 'a33d36484e5bc1f0'),
    SCENARIOS / 'flooding.yaml': ('b49582c00b97496c', '540c326b8f808639'),
    SCENARIOS / 'secoc_replay.yaml': ('8c484cba49071e87', 'd79d5150ce737a0d'),
}


@pytest.mark.parametrize('scenario', sorted(GOLDEN), ids=lambda p: p.stem)
def test_recording_matches_golden_hashes(scenario: Path, tmp_path: Path) -> None:
    out = tmp_path / scenario.stem
    assert cli.main(['run', '--scenario', str(scenario), '--seed', '7', '--mode', 'inprocess',
                     '--duration', str(DURATION_S[scenario.stem]), '--out', str(out),
                     '--quiet']) == 0
    artifacts = json.loads((out / 'manifest.json').read_text())['artifacts']
    table = hashlib.sha256(json.dumps(artifacts, sort_keys=True).encode()).hexdigest()
    assert (artifacts['rosbag2/recording_0.mcap'][:16], table[:16]) == GOLDEN[scenario]
