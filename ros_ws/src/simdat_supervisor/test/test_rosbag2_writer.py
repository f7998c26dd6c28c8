"""The rosbag2 writer's YAML: libyaml's emitter writes the pure-Python SafeDumper's text."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from simdat_supervisor import cli
from simdat_supervisor.recording.rosbag2_writer import TopicQos, dump_yaml

ROOT = Path(__file__).resolve().parents[4]


@pytest.mark.skipif(not getattr(yaml, '__with_libyaml__', False),
                    reason='PyYAML built without libyaml: dump_yaml uses SafeDumper itself')
def test_libyaml_and_python_emitters_write_the_same_metadata(tmp_path: Path) -> None:
    """On a real run's metadata.yaml document (every topic, QoS, custom data) and on the QoS
    profiles the channels carry, both emitters give the same text, and it is the file's."""
    out = tmp_path / 'run'
    assert cli.main(['run', '--scenario', str(ROOT / 'tests/scenarios/short_kinematic.yaml'),
                     '--mode', 'inprocess', '--duration', '0.2', '--out', str(out),
                     '--quiet']) == 0
    text = (out / 'rosbag2' / 'metadata.yaml').read_text()
    document = yaml.safe_load(text)
    assert dump_yaml(document, yaml.CSafeDumper) == dump_yaml(document, yaml.SafeDumper) == text
    for qos in (TopicQos(), TopicQos('best_effort', depth=1), TopicQos(depth=1000)):
        profile = [qos.as_rosbag2()]
        assert dump_yaml(profile, yaml.CSafeDumper) == dump_yaml(profile, yaml.SafeDumper)
