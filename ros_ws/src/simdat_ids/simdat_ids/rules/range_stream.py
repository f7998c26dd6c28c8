"""Range frame by frame (the streaming path of ``range_rule.check``): DLC per id, byte
states and alive counters of every byte/nibble (``auto_byte_fields``), and the bounds and
counters of the profile's signals, against the previous frame of the same id.
"""

from __future__ import annotations

import math

import numpy as np

from simdat_ids.detection.alerts import (
    RULE_RANGE,
    SEVERITY_HIGH,
    SEVERITY_LOW,
    SEVERITY_MEDIUM,
)
from simdat_ids.detection.profile import Profile
from simdat_ids.rules.frame_view import FrameView, ScalarSignal
from simdat_ids.rules.periodicity import PeriodicityModel
from simdat_ids.rules.periodicity_stream import AlertRow
from simdat_ids.rules.range_rule import RangeModel


def _int16(x: int) -> int:
    """``x`` wrapped to int16, as the vectorised counter arithmetic computes it."""
    return ((x + 0x8000) & 0xFFFF) - 0x8000


def _fields(data: bytes) -> list[int]:
    """The 24 counter candidates of ``range_rule.counter_fields``: bytes, then nibbles."""
    nib = []
    for b in data:
        nib.append(b >> 4)
        nib.append(b & 0xF)
    return [*data, *nib]


class _SignalCheck:
    __slots__ = ('sig', 'name', 'dbc', 'dbc_detail', 'low', 'high', 'trained',
                 'trained_detail', 'modulus', 'step', 'counter_detail')

    def __init__(self, sig: ScalarSignal, low: float, high: float, modulus: int,
                 step: int) -> None:
        spec = sig.spec
        self.sig = sig
        self.name = sig.name
        self.dbc = None
        if spec.minimum is not None and spec.maximum is not None and spec.maximum > spec.minimum:
            self.dbc = (spec.minimum, spec.maximum)
        self.dbc_detail = f'{sig.name} outside DBC range'
        self.low, self.high = low, high
        self.trained = math.isfinite(low)
        self.trained_detail = f'{sig.name} outside trained range'
        self.modulus, self.step = modulus, step
        self.counter_detail = f'{sig.name} counter jump'


class RangeStream:
    """Range checks per frame. ``signals`` are the scalar decoders by name; ``periodic``
    the inter-arrival model (counter steps per elapsed slot with ``fit.method: tail``)."""

    def __init__(self, model: RangeModel, profile: Profile, periodic: PeriodicityModel,
                 signals: dict[str, ScalarSignal]) -> None:
        self._known = {k: c for c, k in enumerate(model.keys.tolist())}
        self._dlc_low = model.dlc_low.tolist()
        self._dlc_high = model.dlc_high.tolist()
        self._auto = profile.auto_byte_fields
        need = model.novel_bytes_min
        self._need = need if 0 < need <= 8 else 0
        low, high = model.byte_low, model.byte_high
        bounded = np.asarray(((low > 0) | (high < 255)).any(axis=1)).tolist()
        self._bytes = [list(zip(lo, hi, strict=True)) if b else None
                       for lo, hi, b in zip(low.tolist(), high.tolist(), bounded, strict=True)]
        counters = []
        for mods, steps in zip(model.counter_modulus.tolist(), model.counter_step.tolist(),
                               strict=True):
            fields = [(f, m, s) for f, (m, s) in enumerate(zip(mods, steps, strict=True)) if m]
            counters.append(fields or None)
        self._counters = counters
        self._slots = profile.fit.tail
        self._periodic = {k: p for k, p, ok in zip(periodic.keys.tolist(),
                                                   periodic.period_s.tolist(),
                                                   periodic.periodic.tolist(), strict=True)
                          if ok}
        by_key: dict[int, list[_SignalCheck]] = {}
        for i, name in enumerate(model.signal_names):
            sig = signals.get(name)
            if sig is None:
                continue
            check = _SignalCheck(sig, float(model.signal_low[i]), float(model.signal_high[i]),
                                 int(model.signal_modulus[i]), int(model.signal_step[i]))
            if check.dbc is None and not check.trained and check.modulus <= 0:
                continue  # nothing to judge
            by_key.setdefault(sig.spec.frame_key, []).append(check)
        self._signals = by_key

    def frame(self, f: FrameView, out: list[AlertRow]) -> None:
        """The alerts of frame ``f``."""
        c = self._known.get(f.key, -1)
        if c >= 0:
            if f.dlc < self._dlc_low[c] or f.dlc > self._dlc_high[c]:
                out.append((f.row, RULE_RANGE, 'dlc', float(f.dlc), float(self._dlc_high[c]),
                            SEVERITY_MEDIUM))
            if self._auto:
                self._bytes_and_counters(f, c, out)
        for chk in self._signals.get(f.key, ()):
            self._signal(f, chk, out)

    def _bytes_and_counters(self, f: FrameView, c: int, out: list[AlertRow]) -> None:
        bounds = self._bytes[c]
        if self._need and bounds is not None:
            novel = 0
            for b, (lo, hi) in zip(f.data, bounds, strict=True):
                if b < lo or b > hi:
                    novel += 1
            if novel >= self._need:
                out.append((f.row, RULE_RANGE, 'bytes outside trained states [1]',
                            float(novel), float(self._need), SEVERITY_MEDIUM))
        fields = self._counters[c]
        prev = f.prev
        if fields is None or prev is None:
            return
        slots = 1
        if self._slots:
            period = self._periodic.get(f.key)
            if period is not None:
                gap = (f.t - prev.t) * 1e-9
                slots = min(max(round(gap / (period if period > 0 else 1.0)), 1), 1000)
        cur, before = _fields(f.data), _fields(prev.data)
        jump = 0
        for k, mod, step in fields:
            miss = _int16(_int16(cur[k] - before[k]) - _int16(step * slots)) % mod
            if miss > jump:
                jump = miss
        if jump > 0:
            out.append((f.row, RULE_RANGE, 'alive counter jump [1]', float(jump), 0.0,
                        SEVERITY_MEDIUM))

    def _signal(self, f: FrameView, chk: _SignalCheck, out: list[AlertRow]) -> None:
        value = f.phys.get(chk.name)
        if value is None:
            return
        # v < lo or v > hi is max(lo - v, v - hi) > 0 for finite floats (a - b > 0 iff a > b).
        dbc = chk.dbc
        if dbc is not None and (value < dbc[0] or value > dbc[1]):
            out.append((f.row, RULE_RANGE, chk.dbc_detail, max(dbc[0] - value, value - dbc[1]),
                        0.0, SEVERITY_HIGH))
        if chk.trained and (value < chk.low or value > chk.high):
            out.append((f.row, RULE_RANGE, chk.trained_detail,
                        max(chk.low - value, value - chk.high), 0.0, SEVERITY_LOW))
        if chk.modulus > 0 and f.prev is not None:
            miss = (f.raw[chk.name] - f.prev.raw_of(chk.sig) - chk.step) % chk.modulus
            if miss > 0:
                out.append((f.row, RULE_RANGE, chk.counter_detail, float(miss), 0.0,
                            SEVERITY_MEDIUM))
