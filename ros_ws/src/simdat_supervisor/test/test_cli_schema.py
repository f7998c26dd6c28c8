"""`simdat schema`: JSON Schema of the configuration files, from the validating models."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from simdat_ids.attacks.catalogue import ATTACK_TYPES
from simdat_ids.attacks.schema import ATTACK_MODELS
from simdat_supervisor.cli import main
from simdat_supervisor.cli.schema import SCHEMAS


def _schema(kind: str, capsys: pytest.CaptureFixture[str]) -> dict:
    assert main(['schema', kind]) == 0
    return json.loads(capsys.readouterr().out)


def test_scenario_schema_covers_attacks_and_ids(capsys: pytest.CaptureFixture[str]) -> None:
    schema = _schema('scenario', capsys)
    assert schema['$schema'].endswith('2020-12/schema')
    assert schema['required'] == ['name', 'duration_s', 'environment']
    assert schema['additionalProperties'] is False
    items = schema['properties']['attacks']['items']
    assert sorted(items['discriminator']['mapping']) == sorted(ATTACK_TYPES)
    defs = schema['$defs']
    assert all(d.get('additionalProperties') is False for d in defs.values()), 'unknown keys'
    assert defs['SecocReplay']['properties']['delay_ticks']['minimum'] == 0
    assert defs['IdsSection']['properties'].keys() == {'model', 'profile', 'secoc_key',
                                                         'detector'}
    assert schema['properties']['duration_s']['maximum'] == 86_400.0
    assert defs['EnvironmentConfig']['properties']['vehicles_count']['description']


def test_attack_models_follow_the_catalogue() -> None:
    assert tuple(ATTACK_MODELS) == ATTACK_TYPES


def test_every_registered_kind_exports(capsys: pytest.CaptureFixture[str]) -> None:
    for kind in SCHEMAS:
        assert _schema(kind, capsys)['title'] == f'SimDAT-AV {kind}'
    sweep = _schema('sweep', capsys)
    assert sweep['required'] == ['name', 'scenario', 'grid']


def test_schema_bytes_are_stable_and_written_atomically(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'scenario.schema.json'
    assert main(['schema', 'scenario', '--out', str(out)]) == 0
    capsys.readouterr()
    assert main(['schema', 'scenario']) == 0
    assert out.read_text() == capsys.readouterr().out
    assert [p.name for p in tmp_path.iterdir()] == ['scenario.schema.json']


def test_unknown_kind_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(['schema', 'carla'])
    assert info.value.code == 2


def test_vehicle_preset_schema(capsys: pytest.CaptureFixture[str]) -> None:
    schema = _schema('vehicle', capsys)
    assert schema['required'] == ['name', 'body', 'engine', 'transmission', 'brake']
    defs = schema['$defs']
    assert {'TorqueConverterParams', 'ShiftSchedule', 'CostSelection'} <= defs.keys()
    assert defs['BodyParams']['properties']['drag_coefficient']['maximum'] == 1.0
