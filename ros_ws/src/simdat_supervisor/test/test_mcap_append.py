"""MessageAppender writes the bytes of mcap's own ``Writer.add_message``, chunk for chunk."""

from __future__ import annotations

import io
from typing import Any

import numpy as np
from mcap.reader import make_reader

from simdat_supervisor.recording.mcap_append import MessageAppender
from simdat_supervisor.recording.rosbag2_writer import (
    CHUNK_SIZE_BYTES,
    MCAP_LIBRARY,
    pinned_mcap_writer,
)


def _messages(seed: int, count: int) -> list[tuple[int, int, bytes, int]]:
    """(channel, log time [ns], data, sequence): sizes from 0 bytes to over a chunk, times
    that step back now and then (frames of a tick precede its /clock)."""
    rng = np.random.default_rng(seed)
    out, seq, t = [], [0, 0, 0], 1_000
    for k in range(count):
        channel = int(rng.integers(0, 3))
        size = int(rng.choice([0, 1, 13, 200, 4000, CHUNK_SIZE_BYTES + 7], p=[
            0.05, 0.2, 0.4, 0.25, 0.099, 0.001]))
        t += int(rng.integers(-3_000, 20_000))
        out.append((channel, max(0, t), rng.bytes(size), seq[channel]))
        seq[channel] += 1
        if k % 97 == 0:
            out.append((channel, max(0, t), b'', seq[channel]))
            seq[channel] += 1
    return out


def _started(stream: io.BytesIO) -> tuple[Any, list[int]]:
    """A pinned MCAP writer on ``stream``, started, with one schema and three channels."""
    writer = pinned_mcap_writer(stream)
    writer.start(profile='ros2', library=MCAP_LIBRARY)
    schema = writer.register_schema('t/msg/T', 'ros2msg', b'uint8[] data')
    return writer, [writer.register_channel(f'/c{k}', 'cdr', schema, {'k': str(k)})
                    for k in range(3)]


def _write(messages: list[tuple[int, int, bytes, int]], fast: bool) -> bytes:
    stream = io.BytesIO()
    writer, channels = _started(stream)
    appender = MessageAppender.for_writer(writer, CHUNK_SIZE_BYTES) if fast else None
    assert (appender is not None) == fast
    for k, (channel, time_ns, data, sequence) in enumerate(messages):
        if appender is not None:
            appender.add(channels[channel], time_ns, data, sequence)
        else:
            writer.add_message(channels[channel], log_time=time_ns, data=data,
                               publish_time=time_ns, sequence=sequence)
        if k % 400 == 399:
            writer.flush()   # what Rosbag2Writer.end_tick does every CHUNK_TICKS ticks
    writer.finish()
    return stream.getvalue()


def test_appender_bytes_equal_add_message_across_chunks() -> None:
    messages = _messages(3, 6000)
    fast, reference = _write(messages, True), _write(messages, False)
    assert fast == reference
    summary = make_reader(io.BytesIO(fast)).get_summary()
    assert summary is not None and len(summary.chunk_indexes) > 5
    assert summary.statistics is not None
    assert summary.statistics.message_count == len(messages)


def _write_runs(messages: list[tuple[int, int, bytes, int]]) -> bytes:
    """The same messages through ``add_many``: each run of one channel's messages in one call
    (the flushes at the same messages as ``_write``)."""
    stream = io.BytesIO()
    writer, channels = _started(stream)
    appender = MessageAppender.for_writer(writer, CHUNK_SIZE_BYTES)
    assert appender is not None
    k = 0
    while k < len(messages):
        channel, _, _, sequence = messages[k]
        end = k + 1
        while (end < len(messages) and messages[end][0] == channel and end % 400 != 0
               and messages[end][3] == messages[end - 1][3] + 1):
            end += 1
        appender.add_many(channels[channel], [(t, d) for _, t, d, _ in messages[k:end]],
                          sequence)
        if (end - 1) % 400 == 399:
            writer.flush()
        k = end
    writer.finish()
    return stream.getvalue()


def test_add_many_bytes_equal_add_message_across_chunks() -> None:
    """Runs of one channel (long ones included, some over a chunk's size) give the file of
    ``add_message`` one by one."""
    for seed in (3, 4):
        messages = _messages(seed, 6000)
        # long same-channel runs too: sort blocks of 50 messages by channel, sequences renumbered
        blocks = []
        for start in range(0, len(messages), 50):
            blocks += sorted(messages[start:start + 50], key=lambda m: m[0])
        seq = [0, 0, 0]
        renumbered = []
        for channel, t, data, _ in blocks:
            renumbered.append((channel, t, data, seq[channel]))
            seq[channel] += 1
        for case in (messages, renumbered):
            assert _write_runs(case) == _write(case, False)
    assert _write_runs([]) == _write([], False)


def test_appender_on_an_empty_file_equals_add_message() -> None:
    assert _write([], True) == _write([], False)
