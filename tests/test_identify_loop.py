"""Closing the loop (issue 15 section 4): a preset written by `simdat identify --preset-out`
parameterises a simulated run (scenario `vehicle:` = the preset's path), and that run is
reproducible (`simdat verify` of two runs with the same seed).

The identified log is a 40 s simulated Golf drive (tests/scenarios/identify_golf.yaml); the
run with the identified preset is 10 s of the same scenario. The preset names the ECU timing
the network part wrote beside it (can.ecu_timing), and the run's ECUs transmit by it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from simdat_ids.evaluation.sim_run import read_run
from simdat_supervisor import cli
from simdat_vehicle.vehicle_params import load_vehicle_params

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / 'tests/scenarios/identify_golf.yaml'
DBC = ROOT / 'ros_ws/src/simdat_vehicle/simdat_vehicle/dbc/simdat_vehicle.dbc'


def _run(scenario: Path, out: Path, duration: str) -> None:
    assert cli.main(['run', '--scenario', str(scenario), '--mode', 'inprocess', '--seed', '5',
                     '--duration', duration, '--clients', 'brake,bus,powertrain,sensor',
                     '--out', str(out), '--quiet']) == 0


def test_identified_preset_runs_and_is_reproducible(tmp_path: Path) -> None:
    _run(SCENARIO, tmp_path / 'drive', '40')
    log = tmp_path / 'drive.log'
    assert cli.main(['export', str(tmp_path / 'drive'), '--out', str(log)]) == 0
    preset = tmp_path / 'my_golf.yaml'
    assert cli.main(['identify', str(log), '--dbc', str(DBC), '--preset-base',
                     'golf7_1.4tsi_dsg', '--out', str(tmp_path / 'profile.yaml'),
                     '--preset-out', str(preset)]) == 0
    vehicle = load_vehicle_params(preset)
    profile = yaml.safe_load((tmp_path / 'profile.yaml').read_text())
    ratios = profile['kinematic']['engine']['gear_ratios']
    assert list(vehicle.transmission.gear_ratios) == [ratios[g] for g in sorted(ratios)]
    doc = yaml.safe_load(SCENARIO.read_text())
    doc['vehicle'] = str(preset)
    scenario = tmp_path / 'my_golf_scenario.yaml'
    scenario.write_text(yaml.safe_dump(doc, sort_keys=False))
    _run(scenario, tmp_path / 'a', '10')
    _run(scenario, tmp_path / 'b', '10')
    assert cli.main(['verify', str(tmp_path / 'a'), str(tmp_path / 'b')]) == 0
    # The identified ECU timing is in effect: without it (packaged timing) the bus differs.
    assert vehicle.can.ecu_timing == 'my_golf.ecu_timing.yaml'
    assert (tmp_path / vehicle.can.ecu_timing).is_file()
    packaged = yaml.safe_load(preset.read_text())
    del packaged['can']['ecu_timing']
    (tmp_path / 'packaged_timing.yaml').write_text(yaml.safe_dump(packaged, sort_keys=False))
    doc['vehicle'] = str(tmp_path / 'packaged_timing.yaml')
    scenario.write_text(yaml.safe_dump(doc, sort_keys=False))
    _run(scenario, tmp_path / 'c', '10')
    frames = [read_run(tmp_path / run).frames.time_ns for run in ('a', 'c')]
    assert len(frames[0]) > 0 and not np.array_equal(frames[0], frames[1])
