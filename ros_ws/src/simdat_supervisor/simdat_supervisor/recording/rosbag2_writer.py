"""A streaming rosbag2 writer: ``metadata.yaml`` plus one MCAP file (profile ``ros2``).

Bytes depend only on what is written: every mcap ``Writer`` option is passed explicitly (a
library default that changes between versions cannot change the file), the library string is
fixed, ``metadata.yaml`` is dumped with explicit PyYAML options, and no wall-clock time, host
or path is stored. Chunks are zstd-compressed (``zstandard.compress`` at its level 3 - the mcap
writer offers no level - with ``zstandard`` and ``mcap`` versions recorded in the manifest):
about 3x smaller than uncompressed at a fraction of the tick time, and zstd is what rosbag2 and
Foxglove read natively. LZ4 would be faster but is not installed; uncompressed triples the size.

Crash safety: a chunk is compressed and written when its uncompressed size exceeds
``CHUNK_SIZE_BYTES`` and, at the latest, at the end of every ``CHUNK_TICKS``-th tick (then
the file is flushed and fsynced); the stream is flushed after every tick. After a SIGKILL the
data section holds every message of every completed chunk, so ``recover.py`` restores every
tick whose /clock message (the last of a tick) is in a completed chunk: at most the last
``CHUNK_TICKS`` ticks plus the partial one are lost (1 s simulated at the 20 ms default),
whatever the message sizes. Chunks end at tick counts, never at wall-clock times, so the
bytes stay a function of the scenario and seed; ``bench/recording.py`` measures the cost.
The fsync makes a finished chunk survive a power loss too, not only a killed process. It
stays on the tick loop's thread: run on a worker thread while the next ticks computed, it
made the in-process tick cost more CPU than the wait it saved (the main thread's CPU per tick
+0.03-0.1 ms on this 2-core VM, measured with the sensor's step: issue 14, session 6).
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, Sequence

import yaml
from mcap.writer import CompressionType, IndexType, Writer

from simdat_supervisor.errors import RecordingError
from simdat_supervisor.recording.mcap_append import MessageAppender
from simdat_vehicle.outputs import write_text_atomic

ROSBAG2_VERSION = 9
MCAP_LIBRARY = 'simdat-av rosbag2 writer 1'
CHUNK_SIZE_BYTES = 256 * 1024
CHUNK_TICKS = 50   # a chunk ends after at most this many ticks: the SIGKILL loss bound
CHUNK_COMPRESSION = 'zstd'
RUN_INFO_RECORD = 'simdat_run'
_DURATION_MAX = {'sec': 9223372036, 'nsec': 854775807}


# libyaml's emitter when PyYAML has it (~6x faster on metadata.yaml, ~5 ms a run): the same
# text as the pure-Python SafeDumper on what is written here (plain keys, ints, short ASCII
# strings, nested lists and maps; test_rosbag2_writer compares both on a real run's metadata).
_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


def dump_yaml(document: object, dumper: type = _DUMPER) -> str:
    """YAML text with every formatting option pinned (PyYAML version in the manifest);
    ``dumper`` the PyYAML Dumper class (default libyaml's safe dumper, if built in)."""
    return yaml.dump(document, Dumper=dumper, sort_keys=False,
                     default_flow_style=False, allow_unicode=False, width=100, indent=2,
                     line_break='\n', explicit_start=False, explicit_end=False)


def pinned_mcap_writer(stream: BinaryIO) -> Writer:
    """An mcap Writer with every option explicit (the byte-shaping ones recorded in metadata)."""
    return Writer(stream, chunk_size=CHUNK_SIZE_BYTES, compression=CompressionType.ZSTD,
                  index_types=IndexType.ALL, repeat_channels=True, repeat_schemas=True,
                  use_chunking=True, use_statistics=True, use_summary_offsets=True,
                  enable_crcs=True, enable_data_crcs=False)


@dataclass(frozen=True, slots=True)
class TopicQos:
    """The offered QoS recorded with a topic (what a rosbag2 player will offer again)."""

    reliability: str = 'reliable'
    durability: str = 'volatile'
    depth: int = 100

    @classmethod
    def from_rosbag2(cls, text: str) -> TopicQos:
        """The QoS of a channel's ``offered_qos_profiles`` YAML (what ``add_topic`` stored)."""
        profiles = yaml.safe_load(text) or [{}]
        profile = profiles[0]
        return cls(str(profile.get('reliability', 'reliable')),
                   str(profile.get('durability', 'volatile')), int(profile.get('depth', 100)))

    def as_rosbag2(self) -> dict[str, object]:
        """The QoS profile as rosbag2's metadata.yaml spells it."""
        return {
            'history': 'keep_last',
            'depth': self.depth,
            'reliability': self.reliability,
            'durability': self.durability,
            'deadline': dict(_DURATION_MAX),
            'lifespan': dict(_DURATION_MAX),
            'liveliness': 'automatic',
            'liveliness_lease_duration': dict(_DURATION_MAX),
            'avoid_ros_namespace_conventions': False,
        }


@functools.lru_cache(maxsize=16)
def _qos_yaml(qos: TopicQos) -> str:
    """A channel's ``offered_qos_profiles`` text: one PyYAML dump per QoS and process."""
    return dump_yaml([qos.as_rosbag2()])


@dataclass(slots=True)
class _Topic:
    name: str
    type_name: str
    type_hash: str
    qos: TopicQos
    channel_id: int
    count: int = 0


@dataclass(slots=True)
class _Span:
    start_ns: int | None = None
    end_ns: int = 0
    count: int = 0
    topics: dict[str, _Topic] = field(default_factory=dict)


def recording_options() -> dict[str, str]:
    """The writer choices that shape the bytes, for metadata.yaml and the manifest."""
    return {'chunk_compression': CHUNK_COMPRESSION, 'chunk_compression_level': '3',
            'chunk_size_bytes': str(CHUNK_SIZE_BYTES), 'chunk_ticks': str(CHUNK_TICKS),
            'mcap_library': MCAP_LIBRARY}


class Rosbag2Writer:
    """Write a rosbag2 folder incrementally; ``close`` writes the summary and metadata."""

    def __init__(self, folder: Path, bag_name: str = 'recording') -> None:
        self.folder = folder
        self.mcap_name = f'{bag_name}_0.mcap'
        try:
            folder.mkdir(parents=True, exist_ok=False)
            self._stream: BinaryIO = open(folder / self.mcap_name, 'wb')  # noqa: SIM115
        except OSError as err:
            raise RecordingError(f'{folder}: cannot create the recording: {err}') from err
        self._writer = pinned_mcap_writer(self._stream)
        self._writer.start(profile='ros2', library=MCAP_LIBRARY)
        # add_message's bytes at a fraction of its cost (None: another mcap version)
        self._append = MessageAppender.for_writer(self._writer, CHUNK_SIZE_BYTES)
        self._schemas: dict[str, int] = {}
        self._span = _Span()
        self._closed = False
        self._failed = False
        self._ticks_in_chunk = 0

    @property
    def mcap_path(self) -> Path:
        """The MCAP file being written."""
        return self.folder / self.mcap_name

    def _error(self, err: OSError) -> RecordingError:
        """A write failed (disk full, file size limit): no further byte goes to the file."""
        self._failed = True
        return RecordingError(f'{self.mcap_path}: cannot write: {err.strerror or err}')

    def add_topic(self, name: str, type_name: str, msgdef: str, type_hash: str,
                  qos: TopicQos = TopicQos()) -> None:
        """Register a topic: its type, ros2msg schema, RIHS01 hash and QoS."""
        if name in self._span.topics:
            raise RecordingError(f'{self.folder}: topic {name} added twice')
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(type_name, 'ros2msg', msgdef.encode())
            self._schemas[type_name] = schema_id
        qos_yaml = _qos_yaml(qos)
        channel_id = self._writer.register_channel(
            name, 'cdr', schema_id,
            {'offered_qos_profiles': qos_yaml, 'topic_type_hash': type_hash})
        self._span.topics[name] = _Topic(name, type_name, type_hash, qos, channel_id)

    def add_run_info(self, info: dict[str, str]) -> None:
        """A Metadata record written at once (outside chunks), so it survives a SIGKILL."""
        self._writer.add_metadata(RUN_INFO_RECORD, dict(sorted(info.items())))
        self._stream.flush()

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Write one CDR message of topic at log_time_ns [ns]."""
        if self._failed:
            raise RecordingError(f'{self.mcap_path}: an earlier write failed')
        span = self._span
        entry = span.topics[topic]
        try:
            if self._append is not None:
                self._append.add(entry.channel_id, log_time_ns, data, entry.count)
            else:
                self._writer.add_message(entry.channel_id, log_time=log_time_ns, data=data,
                                         publish_time=log_time_ns, sequence=entry.count)
        except OSError as err:
            raise self._error(err) from err
        entry.count += 1
        if span.start_ns is None:
            span.start_ns = log_time_ns
        if log_time_ns > span.end_ns:
            span.end_ns = log_time_ns
        span.count += 1

    def write_many(self, topic: str, messages: Sequence[tuple[int, bytes]]) -> None:
        """``write`` each (log time [ns], CDR bytes) of ``topic`` in order, in one call."""
        if self._failed:
            raise RecordingError(f'{self.mcap_path}: an earlier write failed')
        if not messages:
            return
        if self._append is None:
            for log_time_ns, data in messages:
                self.write(topic, log_time_ns, data)
            return
        span = self._span
        entry = span.topics[topic]
        try:
            self._append.add_many(entry.channel_id, messages, entry.count)
        except OSError as err:
            raise self._error(err) from err
        entry.count += len(messages)
        high = max(t for t, _ in messages)
        if span.start_ns is None:
            span.start_ns = messages[0][0]
        if high > span.end_ns:
            span.end_ns = high
        span.count += len(messages)

    def flush(self) -> None:
        """Push buffered bytes to the OS (the chunk in progress stays in memory)."""
        self._stream.flush()

    def end_tick(self) -> None:
        """A tick is complete: flush, and every ``CHUNK_TICKS`` ticks end the chunk + fsync."""
        self._ticks_in_chunk += 1
        try:
            if self._ticks_in_chunk < CHUNK_TICKS:
                self._stream.flush()
                return
            self._ticks_in_chunk = 0
            self._writer.flush()   # mcap 1.6: writes the chunk in progress, flushes the stream
            os.fsync(self._stream.fileno())
        except OSError as err:
            raise self._error(err) from err

    def close(self) -> None:
        """Finish the MCAP summary and write ``metadata.yaml``; idempotent."""
        if self._closed:
            return
        self._closed = True
        if self._failed:   # leave the data section as it is: `simdat recover` reads it
            try:
                self._stream.close()
            except OSError:
                pass
            return
        try:
            self._writer.finish()
            self._stream.close()
        except OSError as err:
            try:
                self._stream.close()
            except OSError:
                pass
            raise self._error(err) from err
        write_text_atomic(self.folder / 'metadata.yaml', dump_yaml(self._metadata()))

    def _metadata(self) -> dict[str, object]:
        span = self._span
        start = span.start_ns if span.start_ns is not None else 0
        duration = span.end_ns - start if span.count else 0
        topics = [{
            'topic_metadata': {
                'name': t.name,
                'type': t.type_name,
                'serialization_format': 'cdr',
                'offered_qos_profiles': [t.qos.as_rosbag2()],
                'type_description_hash': t.type_hash,
            },
            'message_count': t.count,
        } for t in span.topics.values()]
        return {'rosbag2_bagfile_information': {
            'version': ROSBAG2_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': span.count,
            'topics_with_message_count': topics,
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.mcap_name],
            'files': [{
                'path': self.mcap_name,
                'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': duration},
                'message_count': span.count,
            }],
            'custom_data': recording_options(),
            'ros_distro': 'jazzy',
        }}

    @property
    def topic_counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return {name: t.count for name, t in self._span.topics.items()}
