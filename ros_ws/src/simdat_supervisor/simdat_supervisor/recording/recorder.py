"""The run recorder: every committed tick into the rosbag2 folder and the Parquet tables.

Order inside a tick is fixed: world, client states (sorted names), CAN frames (bus order),
then /clock = (k + 1) * period. ``log_time`` and ``publish_time`` are simulated time. /clock is
the last message of a tick, so a tick is complete in a (recovered) bag iff its /clock is there.
Both products stream: memory holds one MCAP chunk and one row group per table.
"""

from __future__ import annotations

import hashlib
import struct
from pathlib import Path
from typing import Any, Mapping, Sequence

from simdat_supervisor.can.forensic_bus import BusWindow
from simdat_supervisor.errors import RecordingError
from simdat_supervisor.recording.parquet_writer import PARQUET_OPTIONS, ROW_GROUP_ROWS
from simdat_supervisor.recording.rosbag2_writer import Rosbag2Writer, TopicQos, recording_options
from simdat_supervisor.recording.tables import RunTables
from simdat_supervisor.run.clients import ClientSpec
from simdat_vehicle.can.frame import CanFrame
from simdat_vehicle.protocol.cdr_codec import MessageCatalog, shared_catalog
from simdat_vehicle.protocol.step import StepResult
from simdat_vehicle.protocol.world import WorldState

CLOCK_TOPIC = '/clock'
WORLD_TOPIC = '/simdat/ground_truth/world'
FRAMES_TOPIC = '/simdat/can/frames'
BAG_FOLDER = 'rosbag2'
CLOCK_QOS = TopicQos(reliability='best_effort', depth=1)


_STREAM_ITEM = struct.Struct('<qI')   # log time [ns], length [byte]: then the message bytes


class StreamHasher:
    """SHA-256 of one stream: every message's log time, length and bytes, in order."""

    def __init__(self) -> None:
        self._hash = hashlib.sha256()

    def update(self, log_time_ns: int, data: bytes) -> None:
        """Add one message (log time [ns] and bytes) to the stream's hash."""
        self._hash.update(_STREAM_ITEM.pack(log_time_ns, len(data)) + data)   # one C call

    def update_many(self, messages: Sequence[tuple[int, bytes]]) -> None:
        """``update`` for each (log time [ns], bytes) in order (one hash update)."""
        pack = _STREAM_ITEM.pack
        self._hash.update(b''.join([pack(t, len(data)) + data for t, data in messages]))

    def hexdigest(self) -> str:
        """The stream's SHA-256 (hex)."""
        return self._hash.hexdigest()


def topic_plan(clients: tuple[ClientSpec, ...]) -> list[tuple[str, str, TopicQos]]:
    """(topic, type, QoS) of every recorded topic, in registration order."""
    return ([(CLOCK_TOPIC, 'rosgraph_msgs/msg/Clock', CLOCK_QOS),
             (WORLD_TOPIC, 'simdat_msgs/msg/WorldState', TopicQos())]
            + [(spec.state_topic, spec.state_type, TopicQos()) for spec in clients]
            + [(FRAMES_TOPIC, 'simdat_msgs/msg/CanFrame', TopicQos(depth=1000))])


def recording_manifest() -> dict[str, dict[str, str]]:
    """The byte-shaping writer options of both products, for the manifest."""
    return {'rosbag2': recording_options(),
            'parquet': {**{k: str(v) for k, v in PARQUET_OPTIONS.items()},
                        'row_group_rows': str(ROW_GROUP_ROWS)}}


def run_info(**fields: Any) -> dict[str, str]:
    """The ``run_info`` of RunRecorder (an MCAP Metadata record: string values only)."""
    return {key: ','.join(map(str, value)) if isinstance(value, (list, tuple)) else str(value)
            for key, value in sorted(fields.items())}


class RunRecorder:
    """Writes committed ticks to the rosbag2 MCAP and the Parquet tables; hashes every stream."""
    def __init__(self, run_dir: Path, clients: tuple[ClientSpec, ...],
                 catalog: MessageCatalog | None = None, *,
                 run_info: Mapping[str, str] | None = None, tables: bool = True) -> None:
        self.catalog = catalog or shared_catalog()
        self.bag = Rosbag2Writer(run_dir / BAG_FOLDER)
        if run_info:  # scenario, seed, ...: lets `simdat recover` rebuild the manifest
            self.bag.add_run_info(dict(run_info))
        self.tables = RunTables(run_dir, [spec.name for spec in clients]) if tables else None
        self._tables_closed = False
        self._clients = clients
        self._hashers: dict[str, StreamHasher] = {}
        self.ticks = 0
        # Forensic-bus faults (only when the run has a fault model): error frames and the
        # nodes' last counters, written to the manifest.
        self._error_frames = [0, 0]  # random, forced
        self._nodes: tuple[Any, ...] = ()
        self.run_dir = run_dir
        self.failure: RecordingError | None = None   # the first write that failed
        for topic, type_name, qos in topic_plan(clients):
            self._add(topic, type_name, qos)
        self._frame_serializer = self.catalog.serializer(CanFrame, 'simdat_msgs/msg/CanFrame')

    def _add(self, topic: str, type_name: str, qos: TopicQos) -> None:
        self.bag.add_topic(topic, type_name, self.catalog.msgdef(type_name),
                           self.catalog.type_hash(type_name), qos)
        self._hashers[topic] = StreamHasher()

    def _write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        self.bag.write(topic, log_time_ns, data)
        self._hashers[topic].update(log_time_ns, data)

    def _failed(self, err: RecordingError) -> RecordingError:
        """One line: the file, the reason, how many ticks are safe, and what to do."""
        if self.failure is None:
            self.failure = RecordingError(
                f'{err} (after {self.ticks} recorded ticks); the run is incomplete and has no '
                f'manifest: `simdat recover {self.run_dir}` rebuilds it from the bag (every '
                'completed chunk) once there is space')
        return self.failure

    def record_tick(self, world: WorldState, results: Mapping[str, StepResult[Any]],
                    window: BusWindow, tick_period_ns: int) -> None:
        """Write one committed tick to the bag and the tables (RecordingError on failure)."""
        if self.failure is not None:
            raise self.failure
        try:
            self._record_tick(world, results, window, tick_period_ns)
        except RecordingError as err:
            raise self._failed(err) from err

    def _record_tick(self, world: WorldState, results: Mapping[str, StepResult[Any]],
                     window: BusWindow, tick_period_ns: int) -> None:
        stamp_ns = world.tick * tick_period_ns
        catalog = self.catalog
        self._write(WORLD_TOPIC, stamp_ns,
                    catalog.serialize(world, 'simdat_msgs/msg/WorldState', stamp_ns))
        for spec in self._clients:
            state = results[spec.name].state
            self._write(spec.state_topic, stamp_ns,
                        catalog.serialize(state, spec.state_type, stamp_ns))
        if window.frames:   # the bulk of a tick's messages: written and hashed in one call
            serialize = self._frame_serializer
            messages = [(frame.bus_time_ns, serialize(frame)) for frame in window.frames]
            self.bag.write_many(FRAMES_TOPIC, messages)
            self._hashers[FRAMES_TOPIC].update_many(messages)
        clock_ns = stamp_ns + tick_period_ns
        self._write(CLOCK_TOPIC, clock_ns, catalog.serialize_clock(clock_ns))
        self.bag.end_tick()
        if self.tables is not None:
            self.tables.add_tick(world.tick, stamp_ns, world,
                                 {spec.name: results[spec.name].state for spec in self._clients},
                                 window.frames)
        self.ticks = world.tick + 1
        for error in window.errors:
            self._error_frames[int(error.forced)] += 1
        if window.nodes:
            self._nodes = window.nodes

    def stream_hashes(self) -> dict[str, str]:
        """SHA-256 of every recorded stream, by topic."""
        return {topic: hasher.hexdigest() for topic, hasher in sorted(self._hashers.items())}

    def manifest_fields(self) -> dict[str, Any]:
        """What the recorder adds to the manifest: counts and the byte-shaping options."""
        return {
            'message_counts': self.bag.topic_counts,
            'table_rows': self.tables.row_counts() if self.tables is not None else {},
            'recording': recording_manifest(),
            **({'bus_faults': {
                'error_frames': self._error_frames[0], 'forced_error_frames':
                self._error_frames[1],
                'nodes': {n.node: {'tec': n.tec, 'rec': n.rec, 'state': n.state,
                                   'bus_off_count': n.bus_off_count, 'dropped': n.dropped}
                          for n in self._nodes}}} if self._nodes else {}),
        }

    def close(self) -> None:
        """Finalise the bag and every table; idempotent, the bag first (the primary record).

        After a failed write both are closed as far as they go; ``failure`` then holds the
        first error (the caller reports it and writes no manifest).
        """
        try:
            self.bag.close()
        except RecordingError as err:
            self._failed(err)
        if self.tables is not None and not self._tables_closed:
            self._tables_closed = True
            try:
                self.tables.close()
            except RecordingError as err:
                self._failed(err)
