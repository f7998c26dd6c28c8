"""Append Message records to an mcap ``Writer``'s open chunk: the bytes of ``add_message``.

mcap's ``Writer.add_message`` builds a ``Message`` object per message and writes it field by
field (five ``struct.pack`` calls, two seeks), then updates the statistics and the chunk's
message index: most of the recorder's time per tick (issue 14). ``MessageAppender`` does the
same updates and writes the same record (opcode 0x05, length, channel id, sequence, log time,
publish time, data) with one ``pack``, into the same chunk buffer, and lets the writer end the
chunk exactly where ``add_message`` would (after the first message that takes the chunk over
its size). The file is byte-identical (``test_mcap_append.py`` compares both paths on a real
run; the golden hashes pin the result).

It reaches into the writer's private state, so it is tied to the mcap version it was written
against (``SUPPORTED_MCAP``; mcap is pinned in requirements.txt): with any other version, or
a writer without chunking, ``MessageAppender.for_writer`` returns None and the caller keeps
``add_message``.
"""

from __future__ import annotations

import itertools
import struct
from collections.abc import Callable, Sequence
from importlib import metadata
from typing import Any

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import Writer

SUPPORTED_MCAP = ('1.6.',)   # version prefixes whose Writer internals this mirrors
_MESSAGE_OPCODE = 0x05
_MESSAGE_FIXED_BYTES = 22    # channel id (2) + sequence (4) + log time (8) + publish time (8)
# opcode, record length, channel id, sequence, log time [ns], publish time [ns]
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')
_INDEX_HEAD = struct.Struct('<HI')   # channel id, records length [byte]


class _PackedMessageIndex(MessageIndex):
    """A MessageIndex whose ``write`` packs its records in one call: MessageIndex's bytes."""

    def write(self, stream: RecordBuilder) -> None:
        """Write the record (opcode, length, channel id, records length, the pairs)."""
        records = self.records
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write(_INDEX_HEAD.pack(self.channel_id, 16 * len(records)))
        stream.write(struct.pack(f'<{2 * len(records)}Q',
                                 *itertools.chain.from_iterable(records)))
        stream.finish_record()


def _mcap_supported() -> bool:
    try:
        version = metadata.version('mcap')
    except metadata.PackageNotFoundError:
        return False
    return version.startswith(SUPPORTED_MCAP)


class MessageAppender:
    """``add(channel_id, log_time_ns, data, sequence)``: ``Writer.add_message`` inlined.

    publish time = log time (what the recorder writes). Build it with ``for_writer``.
    """

    def __init__(self, writer: Writer, chunk_size: int) -> None:
        self._stats: Any = writer._Writer__statistics             # type: ignore[attr-defined]
        self._builder: Any = writer._Writer__chunk_builder        # type: ignore[attr-defined]
        self._finalize: Callable[[], None] = \
            writer._Writer__finalize_chunk                         # type: ignore[attr-defined]
        self._chunk_size = chunk_size

    @classmethod
    def for_writer(cls, writer: Writer, chunk_size: int) -> MessageAppender | None:
        """An appender for a chunking writer of a supported mcap version, else None."""
        if not _mcap_supported():
            return None
        try:
            appender = cls(writer, chunk_size)
        except AttributeError:
            return None
        if appender._builder is None or not hasattr(appender._builder, 'record_writer'):
            return None
        return appender

    def add(self, channel_id: int, log_time_ns: int, data: bytes, sequence: int) -> None:
        """Append one message record [ns times]; ends the chunk when it is over its size."""
        stats = self._stats
        if stats.message_count == 0:
            stats.message_start_time = log_time_ns
        elif log_time_ns < stats.message_start_time:
            stats.message_start_time = log_time_ns
        if log_time_ns > stats.message_end_time:
            stats.message_end_time = log_time_ns
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        builder = self._builder
        if builder.num_messages == 0:
            builder.message_start_time = log_time_ns
        elif log_time_ns < builder.message_start_time:
            builder.message_start_time = log_time_ns
        if log_time_ns > builder.message_end_time:
            builder.message_end_time = log_time_ns
        buffer = builder.record_writer._buffer   # a new BytesIO after every chunk
        offset = buffer.tell()
        index = builder.message_indices.get(channel_id)
        if index is None:
            index = builder.message_indices[channel_id] = _PackedMessageIndex(
                channel_id=channel_id, records=[])
        index.records.append((log_time_ns, offset))
        builder.num_messages += 1
        buffer.write(_MESSAGE_HEAD.pack(_MESSAGE_OPCODE, _MESSAGE_FIXED_BYTES + len(data),
                                        channel_id, sequence, log_time_ns, log_time_ns))
        buffer.write(data)
        if buffer.tell() > self._chunk_size:
            self._finalize()

    def add_many(self, channel_id: int, messages: Sequence[tuple[int, bytes]],
                 sequence: int) -> None:
        """``add`` for each (log time [ns], data) in order, sequence numbers counting up from
        ``sequence``: the same records, statistics, indices and chunk ends."""
        if not messages:
            return
        stats = self._stats
        builder = self._builder
        head = _MESSAGE_HEAD.pack
        chunk_size = self._chunk_size
        times = [t for t, _ in messages]
        low, high = min(times), max(times)
        if stats.message_count == 0 or low < stats.message_start_time:
            stats.message_start_time = low
        if high > stats.message_end_time:
            stats.message_end_time = high
        stats.channel_message_counts[channel_id] += len(messages)
        stats.message_count += len(messages)
        buffer = builder.record_writer._buffer
        index = None
        for log_time_ns, data in messages:
            if builder.num_messages == 0:   # the first message of a chunk
                builder.message_start_time = log_time_ns
                buffer = builder.record_writer._buffer
                index = None
            elif log_time_ns < builder.message_start_time:
                builder.message_start_time = log_time_ns
            if log_time_ns > builder.message_end_time:
                builder.message_end_time = log_time_ns
            if index is None:
                index = builder.message_indices.get(channel_id)
                if index is None:
                    index = builder.message_indices[channel_id] = _PackedMessageIndex(
                        channel_id=channel_id, records=[])
            index.records.append((log_time_ns, buffer.tell()))
            builder.num_messages += 1
            buffer.write(head(_MESSAGE_OPCODE, _MESSAGE_FIXED_BYTES + len(data), channel_id,
                              sequence, log_time_ns, log_time_ns))
            buffer.write(data)
            sequence += 1
            if buffer.tell() > chunk_size:
                self._finalize()   # resets the builder: num_messages 0, a new buffer
