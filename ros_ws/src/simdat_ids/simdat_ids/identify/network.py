"""Network identification from a benign CAN log: what every id does on the bus.

``identify_network(batch, train_end_ns)`` looks at the frames before ``train_end_ns`` (all of
them when None) and finds, per CAN id: the DLC, the period and send type (``send_types``), the
release jitter and clock skew (``jitter``, ``skew``), the alive counter (``counters``) and the
checksum (``checksums``); ids that share a clock skew are grouped into sending ECUs. Every
finding carries the frames it came from (time range, count) and an uncertainty. Output order is
sorted (by id key, then by ECU group), so the same frames give the same result.

``NetworkIdentification.profile_fragment()`` gives the integrity / counter / periodicity
entries in the IDS profile's terms (``detection/profile_schema.py``);
``timing_fragment()`` an ``EcuTimingParams``-shaped dict (``simdat_vehicle/can/ecu_timing.py``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from cantools.database.can import Database, Signal

from simdat_ids.detection.frames import EXTENDED_KEY_BIT, FrameBatch
from simdat_ids.identify import send_types
from simdat_ids.identify.checksums import ChecksumFinding, find_checksum
from simdat_ids.identify.counters import CounterFinding, find_counter
from simdat_ids.identify.jitter import MIN_SHAPE_FRAMES, JitterFinding, jitter_finding
from simdat_ids.identify.send_types import GridFit
from simdat_ids.identify.skew import SkewGroup, group_by_skew
from simdat_vehicle.can import timing_stats
from simdat_vehicle.can.ecu_timing import EcuTimingParams, OscillatorParams, default_ecu_timing


@dataclass(frozen=True)
class FrameSpan:
    """The frames a finding came from: first and last bus time [ns] and how many."""

    first_ns: int
    last_ns: int
    frames: int


@dataclass(frozen=True)
class TimingFinding:
    """Period and send type of one id.

    ``period_ns`` is the nominal period (None for an event id), ``measured_period_ns`` the
    fitted grid step on the trace's clock with its standard error ``period_se_ns``;
    ``nominal_on_grid`` says whether the nominal period lies on a whole/half/tenth-ms grid within
    the oscillator tolerance. ``min_gap_ns`` is the shortest gap between two frames (for an
    event id the least time between transmissions).
    """

    send_type: str
    period_ns: int | None
    measured_period_ns: float
    period_se_ns: float
    nominal_on_grid: bool
    grid_frames: int
    extra_frames: int
    skipped_slots: int
    min_gap_ns: int
    skew_ppm: float
    """Measured / nominal period - 1 [ppm] (NaN without a grid): the sender's clock against the
    trace's, positive when the sender's clock runs slow."""
    skew_se_ppm: float


@dataclass(frozen=True)
class IdFinding:
    """Everything found about one CAN id."""

    key: int
    """Id key: the arbitration id, with bit 29 set for an extended id (frames.EXTENDED_KEY_BIT)."""
    span: FrameSpan
    dlc: int
    """The most common DLC [bytes]."""
    dlc_values: tuple[int, ...]
    """Every DLC seen (sorted)."""
    timing: TimingFinding
    jitter: JitterFinding | None = None
    """Release jitter (cyclic and mixed ids with enough grid frames)."""
    ecu: str | None = None
    """The skew group (sending ECU) of the id, None without a skew estimate."""
    counter: CounterFinding | None = None
    checksum: ChecksumFinding | None = None

    @property
    def arbitration_id(self) -> int:
        """The CAN id without the extended-key bit."""
        return self.key & ~EXTENDED_KEY_BIT

    @property
    def is_extended(self) -> bool:
        """Whether the id is a 29-bit one."""
        return bool(self.key & EXTENDED_KEY_BIT)

    @property
    def label(self) -> str:
        """'0x1A0' (standard) or '0x18FEF100x' (extended)."""
        return f'0x{self.arbitration_id:03X}' + ('x' if self.is_extended else '')


@dataclass(frozen=True)
class NetworkIdentification:
    """The identified network: one finding per id (sorted by key)."""

    ids: tuple[IdFinding, ...]
    span: FrameSpan
    train_end_ns: int | None
    ecus: tuple[SkewGroup, ...] = ()
    """Ids grouped by shared clock skew (sorted by skew)."""
    timing_params: EcuTimingParams | None = None
    """The ECU timing model fitted to the cyclic ids (None without any)."""

    def by_key(self) -> Mapping[int, IdFinding]:
        """Findings keyed by id key."""
        return {f.key: f for f in self.ids}

    def profile_fragment(self, database: Database | None = None) -> dict[str, Any]:
        """Entries in the IDS profile schema's terms: integrity, periodicity, provenance.

        ``integrity`` (needs ``database``, the DBC: entries name messages and signals): one
        entry per id whose DBC message has a signal on exactly the bits of the found counter
        and/or checksum, for the checksum kinds the integrity rule checks (toyota, honda,
        autosar_e2e_p1 over the bytes before the CRC, with the data ID found). Findings the
        schema cannot express (other CRC-8s, additive, xor, counters on no DBC signal) are
        listed in ``provenance.network_unmapped``. ``periodicity.min_frames``: the fewest frames
        of a cyclic id in training, at most the schema's default 20.
        """
        cyclic = [f for f in self.ids if f.timing.send_type != send_types.SEND_EVENT]
        min_frames = min((f.span.frames for f in cyclic), default=20)
        integrity, unmapped = _integrity(self.ids, database)
        return {
            'integrity': integrity,
            'periodicity': {'min_frames': max(2, min(20, min_frames))},
            'provenance': {
                'network': (f'simdat_ids.identify.network on {self.span.frames} frames, '
                            f'bus time {self.span.first_ns} .. {self.span.last_ns} ns: '
                            f'{len(self.ids)} ids, {len(cyclic)} cyclic or mixed, '
                            f'{len(self.ecus)} clock groups'),
                'network_unmapped': '; '.join(unmapped) or 'none',
            },
        }

    def timing_fragment(self) -> dict[str, Any]:
        """The fitted ECU timing model as an ``EcuTimingParams``-shaped dict.

        Period classes with cyclic ids are fitted (``timing_stats.fit``: Beta shape, log-normal
        of the jitter scale, skip and overrun rates); the others keep the packaged values.
        ``oscillator.drift_ppm_sd`` is the sd of the ECU groups' skews about their mean (the
        trace clock's own rate cancels), the packaged value with fewer than 2 groups.
        """
        params = self.timing_params or default_ecu_timing()
        doc = params.model_dump(mode='json')
        doc['fitted_on'] = self._fitted_on()
        return doc

    def _fitted_on(self) -> dict[str, Any]:
        return {'frames': self.span.frames, 'first_ns': self.span.first_ns,
                'last_ns': self.span.last_ns, 'train_end_ns': self.train_end_ns,
                'command': 'simdat identify (simdat_ids.identify.network)'}


FIT_MAX_GAPS = 2000
"""At most this many gaps per id go into timing_stats.fit (evenly strided)."""
SIM_MESSAGES_PER_ID = 2
"""Size of timing_stats.fit's simulated search per real id (ecu-timing-fit uses 8: it fits
the packaged file once; here it runs on every log, and 2 keeps it to about a second on ROAD)."""


def _signal_bits(signal: Signal) -> frozenset[int]:
    """Payload bits (byte x 8 + bit) a cantools signal occupies."""
    bits = []
    pos = signal.start
    for _ in range(signal.length):
        bits.append(pos)
        if signal.byte_order == 'little_endian':
            pos += 1
        elif pos % 8 == 0:
            pos += 15  # Motorola: from bit 0 of a byte on to bit 7 of the next
        else:
            pos -= 1
    return frozenset(bits)


def _counter_bits(c: CounterFinding) -> frozenset[int]:
    if c.width <= 8:
        return frozenset(range(c.start_bit, c.start_bit + c.width))
    byte = c.start_bit // 8
    high = byte - 1 if c.big_endian else byte + 1
    return frozenset(list(range(byte * 8, byte * 8 + 8)) + list(range(high * 8, high * 8 + 8)))


def _checksum_entry(k: ChecksumFinding, by_bits: Mapping[frozenset[int], str]
                    ) -> dict[str, Any] | None:
    if k.scheme == 'toyota':
        return {'checksum': 'toyota'} if 'CHECKSUM' in by_bits.values() else None
    if k.scheme == 'honda':
        return {'checksum': 'honda'} if 'CHECKSUM' in by_bits.values() else None
    if k.scheme == 'autosar_e2e_p1' and k.covered == tuple(range(k.byte)) and k.data_ids:
        name = by_bits.get(frozenset(range(k.byte * 8, k.byte * 8 + 8)))
        if name is not None:
            return {'checksum': 'autosar_e2e_p1', 'checksum_signal': name,
                    'data_id': k.data_ids[0]}
    return None


def _integrity(ids: tuple[IdFinding, ...], database: Database | None
               ) -> tuple[list[dict[str, Any]], list[str]]:
    entries: list[dict[str, Any]] = []
    unmapped: list[str] = []
    for f in ids:
        if f.counter is None and f.checksum is None:
            continue
        message = None
        if database is not None:
            try:
                message = database.get_message_by_frame_id(f.arbitration_id)
            except KeyError:
                message = None
        by_bits = ({_signal_bits(s): s.name for s in message.signals}
                   if message is not None else {})
        entry: dict[str, Any] = {}
        if f.checksum is not None:
            found = _checksum_entry(f.checksum, by_bits) if message is not None else None
            if found is None:
                unmapped.append(f'{f.label} checksum {f.checksum.scheme} in byte '
                                f'{f.checksum.byte}')
            else:
                entry.update(found)
        if f.counter is not None:
            name = by_bits.get(_counter_bits(f.counter))
            if name is None:
                unmapped.append(f'{f.label} counter bits {f.counter.start_bit}+'
                                f'{f.counter.width} mod {f.counter.modulo}')
            else:
                entry.update({'counter_signal': name, 'counter_modulo': f.counter.modulo})
        if entry and message is not None:
            entries.append({'message': message.name, **entry})
    return entries, unmapped


def _timing(t: np.ndarray, grid: GridFit | None) -> TimingFinding:
    kind = send_types.send_type(grid)
    min_gap = int(np.min(np.diff(t))) if t.shape[0] > 1 else 0
    if grid is None or kind == send_types.SEND_EVENT:
        measured = float(np.median(np.diff(t))) if t.shape[0] > 1 else math.nan
        return TimingFinding(send_types.SEND_EVENT, None, measured, math.nan, False,
                             0, int(t.shape[0]), 0, min_gap, math.nan, math.nan)
    nominal, on_grid = send_types.nominal_period_ns(grid.measured_period_ns, grid.period_se_ns)
    skew = (grid.measured_period_ns / nominal - 1.0) * 1e6
    skew_se = grid.period_se_ns / nominal * 1e6
    return TimingFinding(kind, nominal, grid.measured_period_ns, grid.period_se_ns, on_grid,
                         grid.grid_frames, grid.extra_frames, grid.skipped_slots, min_gap,
                         skew, skew_se)


def _timing_item(key: int, grid: GridFit, timing: TimingFinding) -> timing_stats.IdTiming:
    """The id in timing_stats' terms: grid frames' gaps over the measured period."""
    assert timing.period_ns is not None
    t = grid.phase_ns + grid.measured_period_ns * grid.slot[grid.on_grid] \
        + grid.residual_ns[grid.on_grid]
    gaps = np.diff(t)
    # timing_stats.fit compares distributions (KS); every stride-th gap of a long log gives
    # the same quantiles at a fraction of the sorting.
    gaps = gaps[::max(1, -(-gaps.shape[0] // FIT_MAX_GAPS))]
    return timing_stats.IdTiming('trace', key, grid.measured_period_ns * 1e-9,
                                 timing.period_ns * 1e-9, gaps / grid.measured_period_ns - 1.0,
                                 timing.skew_ppm)


def _slots(grid: GridFit | None, same: np.ndarray) -> np.ndarray:
    """Grid slots between consecutive kept frames (1 where either is off the grid)."""
    n = int(np.sum(same))
    if grid is None or n < 2:
        return np.ones(max(n - 1, 0), np.int64)
    slot = grid.slot[same]
    step = np.diff(slot)
    ok = (slot[1:] >= 0) & (slot[:-1] >= 0) & (step >= 1)
    return np.where(ok, step, 1).astype(np.int64)


def _oscillator(groups: tuple[SkewGroup, ...], template: OscillatorParams) -> OscillatorParams:
    skews = np.array([g.skew_ppm for g in groups])
    if skews.shape[0] < 2:
        return template
    sd = float(np.std(skews, ddof=1))
    return OscillatorParams(drift_ppm_sd=round(min(sd, template.drift_ppm_limit), 2),
                            drift_ppm_limit=template.drift_ppm_limit,
                            boot_offset_max_ms=template.boot_offset_max_ms)


def _per_id_classes(params: EcuTimingParams, findings: list[IdFinding]) -> EcuTimingParams:
    """Each fitted class's shape and scale log-normal from its ids' own jitter findings
    (median shape of the ids with MIN_SHAPE_FRAMES, mean and sd of ln scale); skips and overruns
    stay timing_stats.fit's."""
    classes = []
    for k, old in enumerate(params.period_classes):
        members = [f.jitter for f in findings if f.jitter is not None
                   and timing_stats.class_of(params, f.timing.measured_period_ns * 1e-9) == k]
        if not members:
            classes.append(old)
            continue
        logs = np.log([max(j.scale, 1e-9) for j in members])
        own = [j.shape for j in members if j.core_frames >= MIN_SHAPE_FRAMES]
        classes.append(old.model_copy(update={
            'shape': round(float(np.median(own)), 3) if own else old.shape,
            'scale_log_mean': round(min(float(np.mean(logs)), 0.0), 4),
            'scale_log_sd': round(float(np.std(logs)), 4)}))
    return params.model_copy(update={'period_classes': tuple(classes)})


def _class_shaped(f: IdFinding, grid: GridFit | None, params: EcuTimingParams) -> IdFinding:
    """An id with too few residuals for its own shape, redone with its class's."""
    if f.jitter is None or f.jitter.core_frames >= MIN_SHAPE_FRAMES or grid is None:
        return f
    cls = params.period_classes[timing_stats.class_of(params, grid.measured_period_ns * 1e-9)]
    jit = jitter_finding(grid.residual_ns[grid.on_grid], grid.measured_period_ns, cls.shape,
                         grid.skipped_slots, grid.slots_spanned)
    return replace(f, jitter=jit)


def identify_network(batch: FrameBatch, train_end_ns: int | None = None
                     ) -> NetworkIdentification:
    """Identify every id of ``batch`` on its frames before ``train_end_ns`` [ns] (all if None).

    Frames are taken in bus order; ids with frames only after the cut are not reported.
    """
    if train_end_ns is not None:
        batch = batch.take(np.nonzero(batch.time_ns < train_end_ns)[0])
    n = len(batch)
    if n == 0:
        return NetworkIdentification((), FrameSpan(0, 0, 0), train_end_ns)
    key = batch.key
    order = np.lexsort((np.arange(n), key))
    sorted_key = key[order]
    starts = np.nonzero(np.r_[True, sorted_key[1:] != sorted_key[:-1]])[0]
    ends = np.r_[starts[1:], n]
    base = []
    for lo, hi in zip(starts, ends, strict=True):
        rows = order[lo:hi]
        t = batch.time_ns[rows]
        dlc = batch.dlc[rows]
        values, counts = np.unique(dlc, return_counts=True)
        span = FrameSpan(int(t[0]), int(t[-1]), int(rows.shape[0]))
        grid = send_types.fit_grid(t)
        timing = _timing(t, grid)
        dlc_mode = int(values[np.argmax(counts)])
        same = dlc == dlc_mode
        data = batch.data[rows[same]]
        checksum = find_checksum(int(sorted_key[lo]), data, dlc_mode)
        counter = find_counter(data, dlc_mode, _slots(grid, same),
                               checksum.bits if checksum is not None else None)
        base.append((IdFinding(int(sorted_key[lo]), span, dlc_mode,
                               tuple(int(v) for v in values), timing, counter=counter,
                               checksum=checksum), grid))
    template = default_ecu_timing()
    periodic = [(f, g) for f, g in base
                if g is not None and f.timing.period_ns is not None
                and f.timing.grid_frames > timing_stats.MIN_GAPS]
    items = [_timing_item(f.key, g, f.timing) for f, g in periodic]
    params = (timing_stats.fit(items, template, sim_messages_per_id=SIM_MESSAGES_PER_ID)
              if items else None)
    groups = group_by_skew([(f.key, f.timing.skew_ppm, f.timing.skew_se_ppm)
                            for f, _ in periodic])
    if params is not None:
        params = params.model_copy(update={
            'oscillator': _oscillator(groups, template.oscillator)})
    ecu_of = {k: g.name for g in groups for k in g.keys}
    findings = []
    for finding, grid in base:
        jit = None
        if params is not None and grid is not None and finding.timing.period_ns is not None:
            cls = params.period_classes[timing_stats.class_of(
                params, grid.measured_period_ns * 1e-9)]
            jit = jitter_finding(grid.residual_ns[grid.on_grid], grid.measured_period_ns,
                                 cls.shape, grid.skipped_slots, grid.slots_spanned)
        findings.append(replace(finding, jitter=jit, ecu=ecu_of.get(finding.key)))
    if params is not None:
        params = _per_id_classes(params, findings)
        findings = [_class_shaped(f, g, params) for f, (_, g) in zip(findings, base, strict=True)]
    whole = FrameSpan(int(batch.time_ns.min()), int(batch.time_ns.max()), n)
    return NetworkIdentification(tuple(findings), whole, train_end_ns, groups, params)
