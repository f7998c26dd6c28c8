"""Read CAN logs into a FrameBatch: a fast vectorised candump path and python-can for the rest.

Bad lines never stop a read: they are counted per reason in a ReadReport with a few examples.
A log of several interfaces (``candump any``, a car's powertrain and radar buses) holds several
buses: their frames judged as one stream would look like doubled and jittered traffic, so the
reader counts the frames of each interface, reads one with ``channel`` and otherwise warns
(``LogWarning``) that it reads them all as one.
"""

from __future__ import annotations

import hashlib
import re
import warnings
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.errors import LogFormatError
from simdat_vehicle.can.frame import MAX_EXTENDED_ID, MAX_STANDARD_ID

MAX_EXAMPLES = 5

# One match per line: a well-formed candump -l frame in the first groups, anything else whole
# in the last group. candump writes 3 hex digits for standard and 8 for extended ids.
_LINE = re.compile(
    r'^[ \t]*(?:\((\d{1,12})\.(\d{1,9})\)[ \t]+(\S+)[ \t]+([0-9A-Fa-f]{1,8})#'
    r'([0-9A-Fa-f]*|R\d*)(?:[ \t]+[RT])?[ \t]*|(.*?))\r?$',
    re.MULTILINE,
)
_CANDUMP_HINT = re.compile(r'^\s*\(\d+\.\d+\)\s+\S+\s+\S+#', re.MULTILINE)
_PYTHON_CAN_SUFFIXES = ('.asc', '.blf', '.csv', '.trc', '.mf4', '.db', '.txt')


class LogWarning(UserWarning):
    """A log that reads, but not as one bus: frames of several interfaces, none chosen."""


@dataclass(frozen=True)
class ReadReport:
    """What a read found: frames kept, lines rejected per reason and a few examples."""

    path: str
    sha256: str
    lines: int
    frames: int
    rejected: tuple[tuple[str, int], ...]
    examples: tuple[tuple[int, str, str], ...]
    first_time_ns: int  # timestamp of the first timestamped line, kept or not (-1: none)
    # frames per interface (candump's IF column, python-can's channel), every interface
    interfaces: tuple[tuple[str, int], ...] = ()
    channel: str | None = None  # the interface read (None: all)

    def summary(self) -> str:
        """One line: lines, frames kept and the rejected lines by reason."""
        parts = ', '.join(f'{reason}={n}' for reason, n in self.rejected) or 'none'
        on = f' on {self.channel}' if self.channel is not None else ''
        text = f'{self.path}: {self.lines} lines, {self.frames} frames{on}, rejected: {parts}'
        for line, reason, excerpt in self.examples:
            text += f'\n  line {line}: {reason}: {excerpt!r}'
        return text


def decode_candump(text: str) -> tuple[FrameBatch, dict[str, int], list[tuple[int, str, str]]]:
    """Decode candump -l text; returns the frames, rejections per reason and examples."""
    batch, errors, examples, _ = decode_candump_report(text)
    return batch, errors, examples


def decode_candump_report(
    text: str, channel: str | None = None,
) -> tuple[FrameBatch, dict[str, int], list[tuple[int, str, str]], int]:
    """decode_candump plus the time of the first timestamped line [ns] (-1 if none); with
    ``channel`` only the lines of that interface are decoded."""
    batch, errors, examples, first_ns, _ = _decode_candump(text, channel)
    return batch, errors, examples, first_ns


def _decode_candump(
    text: str, channel: str | None,
) -> tuple[FrameBatch, dict[str, int], list[tuple[int, str, str]], int, Counter[str]]:
    matches = _LINE.findall(text)
    if matches and matches[-1] == ('', '', '', '', '', '') and text.endswith('\n'):
        matches.pop()
    errors: dict[str, int] = {}
    examples: list[tuple[int, str, str]] = []
    good: list[int] = []

    def reject(line_no: int, reason: str, excerpt: str) -> None:
        errors[reason] = errors.get(reason, 0) + 1
        if len(examples) < MAX_EXAMPLES:
            examples.append((line_no, reason, excerpt[:80]))

    for row, match in enumerate(matches):
        if match[5] or not match[0]:
            if match[5].strip():
                reject(row + 1, _classify(match[5]), match[5])
            continue
        good.append(row)
    interfaces = Counter(matches[r][2] for r in good)
    if not good:
        return FrameBatch.empty(), errors, examples, -1, interfaces
    sec0, frac0 = matches[good[0]][:2]
    first_ns = int(sec0) * 1_000_000_000 + int(frac0.ljust(9, '0'))
    if channel is not None:
        good = [r for r in good if matches[r][2] == channel]
        if not good:
            return FrameBatch.empty(), errors, examples, first_ns, interfaces
    cols = list(zip(*(matches[r] for r in good), strict=True))
    sec, frac, id_hex, data_hex = (np.array(cols[c], dtype=str) for c in (0, 1, 3, 4))
    id_len = np.char.str_len(id_hex)
    data_len = np.char.str_len(data_hex)
    remote = np.char.startswith(data_hex, 'R')
    is_ext = id_len > 3
    id_bytes = bytes.fromhex(''.join(np.char.rjust(id_hex, 8, '0').tolist()))
    ids = np.frombuffer(id_bytes, '>u4').astype(np.int64)
    limit = np.where(is_ext, MAX_EXTENDED_ID, MAX_STANDARD_ID)
    reasons = np.full(len(good), '', dtype=object)
    reasons[(data_len % 2 == 1) & ~remote] = 'odd_hex_length'
    reasons[(data_len > 16) & ~remote] = 'data_too_long'
    reasons[(ids > limit) | ((id_len > 3) & (id_len != 8))] = 'id_out_of_range'
    reasons[remote] = 'remote_frame'
    bad = np.nonzero(reasons != '')[0]
    for row in bad.tolist():
        line = int(good[row])
        reject(line + 1, str(reasons[row]), ':'.join(matches[line][2:5]))
    keep = reasons == ''
    sec, frac, data_hex = sec[keep], frac[keep], data_hex[keep]
    ids, is_ext = ids[keep], is_ext[keep]
    if not keep.any():
        return FrameBatch.empty(), errors, examples, first_ns, interfaces
    time_ns = sec.astype(np.int64) * 1_000_000_000 + np.char.ljust(frac, 9, '0').astype(np.int64)
    dlc = (np.char.str_len(data_hex) // 2).astype(np.uint8)
    padded = ''.join(np.char.ljust(data_hex, 16, '0').tolist())
    payload = np.frombuffer(bytes.fromhex(padded), np.uint8).reshape(-1, 8)
    batch = FrameBatch(time_ns, ids.astype(np.uint32), dlc, payload.copy(), is_ext)
    return batch, errors, examples, first_ns, interfaces


def _classify(line: str) -> str:
    if '#' not in line:
        return 'malformed_line'
    head, _, data = line.rpartition('#')
    if '##' in line:
        return 'can_fd_unsupported'
    if not re.fullmatch(r'[0-9A-Fa-f]*', data.split()[0] if data.split() else ''):
        return 'bad_hex'
    if not re.search(r'\(\d+\.\d+\)', head):
        return 'bad_timestamp'
    return 'malformed_line'


MAX_LOG_BYTES = 2 << 30
"""Largest CAN log read [bytes] (2 GiB): it is read and decoded in memory."""


def read_log(path: str | Path, channel: str | None = None) -> tuple[FrameBatch, ReadReport]:
    """Read any supported log; candump text takes the vectorised path. ``channel``: read only
    the frames of that interface (LogFormatError naming the interfaces if it has none)."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_LOG_BYTES:
            raise LogFormatError(f'{path}: {size} bytes, larger than the limit of '
                                 f'{MAX_LOG_BYTES} bytes for a CAN log (split it)')
        raw = path.read_bytes()
    except OSError as err:
        raise LogFormatError(f'{path}: cannot read: {err.strerror}') from err
    digest = hashlib.sha256(raw).hexdigest()
    suffix = path.suffix.lower()
    if suffix in _PYTHON_CAN_SUFFIXES and suffix != '.txt':
        batch, errors, examples, lines, first_ns, interfaces = _read_python_can(path, channel)
    else:
        text = raw.decode('utf-8', errors='replace')
        if not _CANDUMP_HINT.search(text[:65536]):
            raise LogFormatError(f'{path}: not a candump -l log (no "(SEC.USEC) IF ID#DATA" line)')
        batch, errors, examples, first_ns, interfaces = _decode_candump(text, channel)
        lines = text.count('\n') + (0 if text.endswith('\n') or not text else 1)
    counts = tuple(sorted(interfaces.items()))
    listed = ', '.join(f'{name} {n}' for name, n in counts) or 'none'
    if channel is not None and channel not in interfaces:
        raise LogFormatError(f'{path}: no frames on interface {channel!r} (frames per '
                             f'interface: {listed})')
    if channel is None and len(counts) > 1:
        warnings.warn(f'{path.name}: {len(counts)} interfaces (frames per interface: {listed}) '
                      'read as one bus; choose one with --channel', LogWarning, stacklevel=2)
    report = ReadReport(
        path=path.name,
        sha256=digest,
        lines=lines,
        frames=len(batch),
        rejected=tuple(sorted(errors.items())),
        examples=tuple(examples),
        first_time_ns=first_ns,
        interfaces=counts,
        channel=channel,
    )
    return batch, report


def _read_python_can(
    path: Path, channel: str | None,
) -> tuple[FrameBatch, dict[str, int], list[tuple[int, str, str]], int, int, Counter[str]]:
    """(frames, rejections, examples, messages read, first timestamp [ns] or -1, frames per
    channel) of a python-can log; with ``channel`` only that channel's frames are kept."""
    import can

    errors: dict[str, int] = {}
    examples: list[tuple[int, str, str]] = []
    messages: list[can.Message] = []
    try:
        reader = can.LogReader(str(path))
    except Exception as err:  # noqa: BLE001 - readers raise struct.error, BLFParseError, ...
        reason = ' '.join(str(err).split()) or type(err).__name__
        raise LogFormatError(f'{path}: not a valid {path.suffix} log (python-can cannot open '
                             f'it: {reason})') from err
    try:
        with reader:
            for msg in reader:
                messages.append(msg)
    except Exception as err:  # noqa: BLE001 - any reader failure ends the read, frames kept
        errors['reader_error'] = errors.get('reader_error', 0) + 1
        examples.append((len(messages) + 1, 'reader_error', str(err)[:80]))
    first_ns = round(float(messages[0].timestamp) * 1e9) if messages else -1
    names = [str(msg.channel) if msg.channel is not None else '' for msg in messages]
    interfaces = Counter(names)
    if channel is not None:
        kept = [msg for msg, name in zip(messages, names, strict=True) if name == channel]
    else:
        kept = messages
    batch = FrameBatch.from_messages(kept, errors)
    return batch, errors, examples, len(messages), first_ns, interfaces


def candump_text(batch: FrameBatch, interface: str = 'can0') -> str:
    """``batch`` as candump -l text, one line per frame on ``interface`` (microsecond times
    when every time is a whole microsecond, as candump writes; else nanoseconds, which
    ``read_log`` reads back exactly)."""
    times = batch.time_ns.tolist()
    micro = all(t % 1000 == 0 for t in times)
    lines = []
    for t, ident, dlc, row, ext in zip(times, batch.arbitration_id.tolist(), batch.dlc.tolist(),
                                       batch.data, batch.is_extended.tolist(), strict=True):
        sec, frac = divmod(t, 1_000_000_000)
        stamp = f'{sec}.{frac // 1000:06d}' if micro else f'{sec}.{frac:09d}'
        can_id = f'{ident:08X}' if ext else f'{ident:03X}'
        lines.append(f'({stamp}) {interface} {can_id}#{bytes(row[:dlc]).hex().upper()}\n')
    return ''.join(lines)
