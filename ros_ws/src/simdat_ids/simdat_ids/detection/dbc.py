"""DBC files as the IDS reads them: opendbc-style imports and real-world imperfections.

- ``CM_ "IMPORT other.dbc";`` lines (opendbc's generator sources) are replaced by the named
  file's text, read from the same folder, before parsing (opendbc's generator does the same).
- A DBC that cantools' strict load refuses still loads: it is parsed without the strict
  checks, then every message is checked here; signals that overlap another signal of their
  message, or lie outside the message, are skipped, and the caller gets one warning line per
  message naming what was skipped. Everything else of the file stays usable.
- Signals are keyed ``MESSAGE.SIGNAL`` (``SPEED.CHECKSUM``), so names that repeat across
  messages (CHECKSUM in 13 Toyota messages) stay apart.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from simdat_ids.detection.frames import EXTENDED_KEY_BIT
from simdat_ids.detection.signals import SignalSpec
from simdat_ids.errors import ProfileError

_IMPORT = re.compile(r'CM_ "IMPORT (.*?)";[ \t]*\r?\n?')
MAX_IMPORT_DEPTH = 4


@dataclass(frozen=True)
class DbcSignals:
    """Every usable signal of a DBC, by ``MESSAGE.SIGNAL``, and what was skipped."""

    signals: dict[str, SignalSpec]
    warnings: tuple[str, ...]
    messages: dict[str, tuple[int, int]]  # message name -> (frame key, length in bytes)

    def resolve(self, name: str) -> str:
        """The ``MESSAGE.SIGNAL`` key of ``name`` (either form; a bare name must be unique)."""
        if name in self.signals:
            return name
        hits = sorted(k for k in self.signals if k.split('.', 1)[1] == name)
        if len(hits) == 1:
            return hits[0]
        if hits:
            raise ProfileError(f'signal {name!r} is in {len(hits)} messages: name it '
                               f'MESSAGE.SIGNAL (e.g. {hits[0]})')
        raise ProfileError(f'signal {name!r} not in the DBC')


def dbc_text(path: Path, depth: int = 0) -> str:
    """The DBC text with its IMPORT comments replaced by the imported files, in order."""
    try:
        text = path.read_text(encoding='utf-8', errors='replace')
    except OSError as err:
        raise ProfileError(f'dbc {path}: cannot read: {err.strerror}') from err
    imports = _IMPORT.findall(text)
    if not imports:
        return text
    if depth >= MAX_IMPORT_DEPTH:
        raise ProfileError(f'dbc {path}: IMPORTs nested deeper than {MAX_IMPORT_DEPTH}')
    parts = [dbc_text(path.parent / name, depth + 1) + '\n' for name in imports]
    return ''.join(parts) + _IMPORT.sub('', text)


def load_dbc(path: Path) -> DbcSignals:
    """Parse ``path`` (imports resolved); strict first, then leniently with warnings."""
    import cantools

    text = dbc_text(path)
    errors = cantools.database.errors.Error
    warnings: list[str] = []
    try:
        db = cantools.database.load_string(text, database_format='dbc')
    except errors as strict_err:
        try:
            db = cantools.database.load_string(text, database_format='dbc', strict=False)
        except errors as err:
            raise ProfileError(f'dbc {path}: {err}') from err
        warnings.append(f'dbc {path.name}: strict load refused ({strict_err}); '
                        'loaded without strict checks')
    if not isinstance(db, cantools.database.can.Database):
        raise ProfileError(f'dbc {path}: not a CAN database')
    signals: dict[str, SignalSpec] = {}
    messages: dict[str, tuple[int, int]] = {}
    for msg in sorted(db.messages, key=lambda m: (m.frame_id, m.name)):
        key = msg.frame_id | (EXTENDED_KEY_BIT if msg.is_extended_frame else 0)
        messages[msg.name] = (key, int(msg.length))
        specs = {sig.name: _spec(f'{msg.name}.{sig.name}', key, sig) for sig in msg.signals}
        bad = _bad_signals(msg, specs)
        for name in sorted(bad):
            del specs[name]
        if bad:
            reasons = '; '.join(sorted(set(bad.values())))
            warnings.append(f'dbc {path.name}: message {msg.name} (0x{msg.frame_id:X}): '
                            f'skipped {", ".join(sorted(bad))} ({reasons})')
        for spec in specs.values():
            signals[spec.name] = spec
    return DbcSignals(signals, tuple(warnings), messages)


def signal_bits(spec: SignalSpec) -> frozenset[int]:
    """Bit positions (byte * 8 + bit, bit 0 = LSB) the signal occupies."""
    bits = []
    pos = spec.start_bit
    for _ in range(spec.length):
        bits.append(pos)
        if spec.big_endian:  # sawtooth: MSB first, down the byte, then the next byte's bit 7
            pos = pos + 15 if pos % 8 == 0 else pos - 1
        else:
            pos += 1
    return frozenset(bits)


def _bad_signals(msg: Any, specs: dict[str, SignalSpec]) -> dict[str, str]:
    """Signals to skip, with the reason: outside the message or overlapping another."""
    bad: dict[str, str] = {}
    limit = 8 * int(msg.length)
    bits = {name: signal_bits(spec) for name, spec in specs.items()}
    mux = {s.name: s.multiplexer_ids for s in msg.signals}
    for name, b in bits.items():
        if max(b) >= limit or min(b) < 0:
            bad[name] = f'{name} lies outside the {msg.length}-byte message'
    names = sorted(bits)
    for i, a in enumerate(names):
        for b_name in names[i + 1:]:
            ma, mb = mux.get(a), mux.get(b_name)
            if ma and mb and not set(ma) & set(mb):
                continue  # multiplexed alternatives never share a frame
            if bits[a] & bits[b_name]:
                reason = f'{a} and {b_name} overlap'
                bad.setdefault(a, reason)
                bad.setdefault(b_name, reason)
    return bad


def _spec(name: str, key: int, sig: Any) -> SignalSpec:
    return SignalSpec(
        name=name,
        frame_key=key,
        start_bit=sig.start,
        length=sig.length,
        big_endian=sig.byte_order == 'big_endian',
        signed=sig.is_signed,
        scale=float(sig.scale),
        offset=float(sig.offset),
        minimum=None if sig.minimum is None else float(sig.minimum),
        maximum=None if sig.maximum is None else float(sig.maximum),
        unit=sig.unit or '',
        states=tuple(sorted(float(raw) * float(sig.scale) + float(sig.offset)
                            for raw in (sig.choices or {}))),
    )
