"""A masquerade written into a recorded CAN log: one signal of one message replaced in a window.

What a masquerading ECU does on a real bus, applied to a benign drive: the genuine sender is
silenced and the attacker sends the message on the genuine schedule, with the genuine values
but one, and with valid checksums. So every frame keeps its time, id, length and every other
bit; the named signal is set to a constant, or ramped linearly from its last genuine value
before the window; the message's checksum (the profile's ``integrity:`` entries) is computed
again, so the frames pass every check a receiver makes (the counters are the genuine ones).
The frames of the message inside the window are the labelled ones (``MasqueradeResult.hit``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.profile import Profile
from simdat_ids.detection.signals import SignalSpec, decode_raw, encode_raw
from simdat_ids.errors import InputError
from simdat_ids.rules.integrity_stream import frame_checksum


@dataclass(frozen=True)
class Masquerade:
    """Signal ``signal`` (the profile's MESSAGE.SIGNAL name) set to ``value`` [its unit] from
    ``start_s`` for ``duration_s`` [s from the capture's first line], reached over ``ramp_s``
    [s] from the last genuine value (0: at once)."""

    signal: str
    value: float
    start_s: float
    duration_s: float
    ramp_s: float = 0.0


@dataclass(frozen=True)
class MasqueradeResult:
    """The masqueraded frames (``batch``), which of them the attacker wrote (``hit``), the
    genuine value the ramp starts from [signal unit] and the window [ns, absolute]."""

    batch: FrameBatch
    hit: np.ndarray
    start_value: float
    window_ns: tuple[int, int]


def masquerade(batch: FrameBatch, capture_start_ns: int, profile: Profile,
               attack: Masquerade) -> MasqueradeResult:
    """Write ``attack`` into ``batch`` (a log's frames; its first line at
    ``capture_start_ns``); InputError naming what is wrong when it cannot act."""
    spec = profile.signals.get(attack.signal)
    if spec is None:
        known = ', '.join(sorted(profile.signals)[:6])
        raise InputError(f'--signal {attack.signal}: not a signal of profile {profile.name} '
                         f'(its signals: {known}, ...)')
    if not (attack.duration_s > 0.0 and attack.ramp_s >= 0.0 and attack.start_s >= 0.0):
        raise InputError(f'masquerade window: start {attack.start_s} s, duration '
                         f'{attack.duration_s} s, ramp {attack.ramp_s} s: need start >= 0, '
                         'duration > 0, ramp >= 0')
    raw_target = _raw(spec, attack.value, attack.signal)
    start_ns = capture_start_ns + round(attack.start_s * 1e9)
    end_ns = start_ns + round(attack.duration_s * 1e9)
    t = batch.time_ns
    carries = (batch.key == spec.frame_key) & (batch.dlc >= spec.bytes_needed)
    hit = carries & (t >= start_ns) & (t < end_ns)
    if not hit.any():
        raise InputError(f'--signal {attack.signal}: no frame of its message (id '
                         f'0x{spec.frame_key & 0x1FFFFFFF:X}) in the window '
                         f'{attack.start_s}..{attack.start_s + attack.duration_s} s')
    before = np.nonzero(carries & (t < start_ns))[0]
    if before.shape[0] == 0:
        raise InputError(f'--signal {attack.signal}: no genuine frame before {attack.start_s} s '
                         'to start from (the masquerade needs a benign start)')
    start_raw = int(decode_raw(batch.data[before[-1:]], spec)[0])
    checks = [c for c in profile.integrity
              if c.frame_key == spec.frame_key and c.checksum is not None]
    data = batch.data.copy()
    ramp_ns = round(attack.ramp_s * 1e9)
    for row in np.nonzero(hit)[0].tolist():
        share = 1.0 if ramp_ns == 0 else min((int(t[row]) - start_ns) / ramp_ns, 1.0)
        raw = raw_target if share >= 1.0 else round(start_raw + (raw_target - start_raw) * share)
        payload = encode_raw(bytes(data[row]), spec, raw)
        dlc = int(batch.dlc[row])
        for chk in checks:
            if dlc >= chk.length and chk.checksum_spec is not None:
                payload = encode_raw(payload, chk.checksum_spec,
                                    frame_checksum(chk, payload, dlc))
        data[row] = np.frombuffer(payload, np.uint8)
    out = FrameBatch(batch.time_ns, batch.arbitration_id, batch.dlc, data, batch.is_extended)
    return MasqueradeResult(out, hit, start_raw * spec.scale + spec.offset, (start_ns, end_ns))


def _raw(spec: SignalSpec, value: float, name: str) -> int:
    """The raw integer of physical ``value``; InputError when the signal cannot carry it."""
    raw = round((value - spec.offset) / spec.scale)
    low, high = ((-(1 << (spec.length - 1)), (1 << (spec.length - 1)) - 1) if spec.signed
                 else (0, (1 << spec.length) - 1))
    if not low <= raw <= high:
        raise InputError(f'--value {value}: {name} carries {low * spec.scale + spec.offset:g}..'
                         f'{high * spec.scale + spec.offset:g} {spec.unit}'.rstrip())
    return raw

