"""The run recorder: every committed tick into the rosbag2 folder, plus stream hashes.

Order inside a tick is fixed: world, client states (sorted names), CAN frames (bus order),
then /clock = (k + 1) * period. ``log_time`` and ``publish_time`` are simulated time.
"""

from __future__ import annotations

import hashlib
import struct
from pathlib import Path
from typing import Any, Mapping

from simdat_supervisor.cdr_codec import MessageCatalog
from simdat_supervisor.clients import ClientSpec
from simdat_supervisor.forensic_bus import BusWindow
from simdat_supervisor.rosbag2_writer import Rosbag2Writer, TopicQos
from simdat_vehicle.step import StepResult
from simdat_vehicle.world import WorldState

CLOCK_TOPIC = '/clock'
WORLD_TOPIC = '/simdat/ground_truth/world'
FRAMES_TOPIC = '/simdat/can/frames'
BAG_FOLDER = 'rosbag2'
CLOCK_QOS = TopicQos(reliability='best_effort', depth=1)


class StreamHasher:
    """SHA-256 of one stream: every message's log time, length and bytes, in order."""

    def __init__(self) -> None:
        self._hash = hashlib.sha256()

    def update(self, log_time_ns: int, data: bytes) -> None:
        self._hash.update(struct.pack('<qI', log_time_ns, len(data)))
        self._hash.update(data)

    def hexdigest(self) -> str:
        return self._hash.hexdigest()


class RunRecorder:
    def __init__(self, run_dir: Path, clients: tuple[ClientSpec, ...],
                 catalog: MessageCatalog | None = None) -> None:
        self.catalog = catalog or MessageCatalog()
        self.bag = Rosbag2Writer(run_dir / BAG_FOLDER)
        self._clients = clients
        self._hashers: dict[str, StreamHasher] = {}
        self.ticks = 0
        self._add(CLOCK_TOPIC, 'rosgraph_msgs/msg/Clock', CLOCK_QOS)
        self._add(WORLD_TOPIC, 'simdat_msgs/msg/WorldState')
        for spec in clients:
            self._add(spec.state_topic, spec.state_type)
        self._add(FRAMES_TOPIC, 'simdat_msgs/msg/CanFrame', TopicQos(depth=1000))

    def _add(self, topic: str, type_name: str, qos: TopicQos = TopicQos()) -> None:
        self.bag.add_topic(topic, type_name, self.catalog.msgdef(type_name),
                           self.catalog.type_hash(type_name), qos)
        self._hashers[topic] = StreamHasher()

    def _write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        self.bag.write(topic, log_time_ns, data)
        self._hashers[topic].update(log_time_ns, data)

    def record_tick(self, world: WorldState, results: Mapping[str, StepResult[Any]],
                    window: BusWindow, tick_period_ns: int) -> None:
        stamp_ns = world.tick * tick_period_ns
        catalog = self.catalog
        self._write(WORLD_TOPIC, stamp_ns,
                    catalog.serialize(world, 'simdat_msgs/msg/WorldState', stamp_ns))
        for spec in self._clients:
            state = results[spec.name].state
            self._write(spec.state_topic, stamp_ns,
                        catalog.serialize(state, spec.state_type, stamp_ns))
        for frame in window.frames:
            self._write(FRAMES_TOPIC, frame.bus_time_ns,
                        catalog.serialize(frame, 'simdat_msgs/msg/CanFrame'))
        clock_ns = stamp_ns + tick_period_ns
        self._write(CLOCK_TOPIC, clock_ns, catalog.serialize_clock(clock_ns))
        self.bag.flush()
        self.ticks = world.tick + 1

    def stream_hashes(self) -> dict[str, str]:
        return {topic: hasher.hexdigest() for topic, hasher in sorted(self._hashers.items())}

    def close(self) -> None:
        self.bag.close()
