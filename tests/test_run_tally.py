"""The end-of-run scoring in chunks of frames (evaluation/run_tally.py, issue 14) gives the
figures of the whole-run scoring (``summarize`` over a run read back), on real in-process
runs written to disk: three attacks in one run (suspension, flooding, RPM spoof: per-attack
positives and the suspension's silenced ids) and a run without attacks."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from simdat_ids.evaluation.run_tally import summarize_recorded
from simdat_ids.evaluation.sim_eval import summarize, summarize_run
from simdat_ids.evaluation.sim_run import read_run
from simdat_supervisor.cli import main

SCENARIOS = (Path(__file__).resolve().parents[1] / 'ros_ws/src/simdat_ids/simdat_ids/config'
             / 'scenarios')


def _run(tmp_path: Path, attacks: list[dict[str, object]]) -> Path:
    doc = yaml.safe_load((SCENARIOS / 'suspension.yaml').read_text(encoding='utf-8'))
    doc['duration_s'] = 8.0
    doc['attacks'] = attacks
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_text(yaml.safe_dump(doc), encoding='utf-8')
    out = tmp_path / 'run'
    assert main(['run', '--mode', 'inprocess', '--scenario', str(scenario), '--out',
                 str(out)]) == 0
    return out


def _whole(run_dir: Path) -> str:
    run = read_run(run_dir)
    last_tick = max((t for t, _, _ in run.ids_states), default=0)
    return repr(summarize(run, run.alerts, 'recorded', last_tick * run.tick_period_ns))


@pytest.mark.parametrize('attacks', [
    [{'type': 'suspension', 'start_tick': 100, 'duration_ticks': 60, 'ecu': 'brake'},
     {'type': 'flooding', 'start_tick': 180, 'duration_ticks': 50},
     {'type': 'rpm_spoof', 'start_tick': 260, 'duration_ticks': 60, 'rpm': 6500.0}],
    [],
], ids=['three_attacks', 'benign'])
def test_chunks_give_the_whole_run_figures(tmp_path: Path, attacks: list[dict[str, object]],
                                           capsys: pytest.CaptureFixture[str]) -> None:
    run_dir = _run(tmp_path, attacks)
    capsys.readouterr()
    whole = _whole(run_dir)
    if attacks:
        assert 'suspension' in whole and 'flooding' in whole and 'rpm_spoof' in whole
    # Chunks of 1 frame up to one chunk: every cut falls between two bus times.
    for chunk in (1, 7, 97, 4096, 1 << 30):
        summary = summarize_recorded(run_dir, chunk)
        assert summary is not None
        assert repr(summary) == whole, chunk
    assert repr(summarize_run(run_dir)) == whole


def test_frames_out_of_bus_order_are_scored_whole(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """A recording whose frame times step back (not one the recorder writes: rewritten here
    with two frames' bus times swapped) cannot be cut into chunks: summarize_recorded says
    so and summarize_run scores the whole run."""
    from dataclasses import replace

    from mcap.reader import make_reader
    from mcap.writer import Writer

    from simdat_ids.evaluation.sim_run import FRAMES_TOPIC
    from simdat_vehicle.protocol.cdr_codec import shared_catalog

    run_dir = _run(tmp_path, [])
    capsys.readouterr()
    (bag,) = sorted((run_dir / 'rosbag2').glob('*.mcap'))
    store = shared_catalog()._store
    with bag.open('rb') as stream:
        records = list(make_reader(stream).iter_messages())
    frames = [k for k, (_, c, _) in enumerate(records) if c.topic == FRAMES_TOPIC]
    a, b = frames[40], frames[41]
    msg_a = store.deserialize_cdr(records[a][2].data, records[a][0].name)
    msg_b = store.deserialize_cdr(records[b][2].data, records[b][0].name)
    assert msg_a.bus_time_ns < msg_b.bus_time_ns
    swapped = {a: replace(msg_a, bus_time_ns=msg_b.bus_time_ns),
               b: replace(msg_b, bus_time_ns=msg_a.bus_time_ns)}
    with bag.open('wb') as stream:
        writer = Writer(stream)
        writer.start('ros2', 'simdat')
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for k, (schema, channel, message) in enumerate(records):
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                            schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id],
                    channel.metadata)
            data = (bytes(store.serialize_cdr(swapped[k], schema.name)) if k in swapped
                    else message.data)
            writer.add_message(channels[channel.id], message.log_time, data,
                               message.publish_time, message.sequence)
        writer.finish()
    assert summarize_recorded(run_dir) is None
    assert repr(summarize_run(run_dir)) == _whole(run_dir)
