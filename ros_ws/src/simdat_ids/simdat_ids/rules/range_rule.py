"""Range: signal bounds (DBC/profile and training min/max with margin), DLC per id, and
alive-counter continuity (a counter field must advance by its learned step).

Training bounds a named signal only when its layout declares states (an integer without unit,
scale or offset) and training saw at most MAX_ENUMERATED_VALUES values of it: a speed, a pedal
or an engine speed keeps only its DBC range, since a drive parked during training would
otherwise be flagged for every frame it drives. The bound spans the states the DBC's value
table names too (P, R, N, D of a selector), seen in training or not.

Without a DBC (``auto_byte_fields``) every byte of every id is a field and every byte and
nibble is a counter candidate, which is how spoofs that copy a frame but repeat its counter
are told apart from the genuine frame they shadow.

With the profile's ``fit.method: tail`` (the new rule set): a counter may advance by one step
per period slot elapsed (a frame dropped on a loaded bus is no jump); a counter candidate
whose wraps carry into a neighbouring byte is the low part of a wider value, not a counter.

Byte states in the new rule set are judged per frame, not per byte: a frame is flagged when
at least ``novel_bytes_min`` of its bytes lie outside their trained states (the bounds of
the bytes that took at most MAX_ENUMERATED_VALUES values in training). That count is decided
on the training frames by cross-validation over the training captures
(``novel_bytes_threshold``): states learned on all captures but one, the novel bytes of each
benign frame of the capture left out counted, and the threshold is one more than the most
any held-out frame had. A byte or two leaving its states is what a slowly moving value or a
changed mode does on another drive; a frame whose many bytes all leave their states at once
is what no held-out capture showed. When every byte of some held-out frame was novel the
threshold is 9 and the check is off: a trained decision, replacing the profile switch
``learn_byte_states`` of the paper rule set. With a single training capture the check is
off (threshold 9): the two halves of one capture of seconds share its drive state and are
no independent benign sample (measured on ROAD: halves of the benign start give 5, the
pooled captures left out one at a time 7, and the scored parts of two captures have many
benign frames with 5 or 6 novel bytes; that last figure was seen on scored data, which is
why this rule is stated, not tuned).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simdat_ids.detection.alerts import (
    RULE_RANGE,
    SEVERITY_HIGH,
    SEVERITY_LOW,
    SEVERITY_MEDIUM,
    AlertBuilder,
    AlertColumns,
)
from simdat_ids.detection.profile import Profile
from simdat_ids.detection.signals import SignalSpec, decode, decode_raw
from simdat_ids.rules.features import Features, codes
from simdat_ids.rules.periodicity import PeriodicityModel

N_COUNTER_FIELDS = 24  # 8 bytes then 16 nibbles (high nibble of byte k at 8 + 2k)
MIN_COUNTER_FRAMES = 50
COUNTER_CONSISTENCY = 0.995
# Trained bounds only for enumerated fields (states, flags): a continuous field's training
# range reflects the manoeuvres of the training drive, not the field's limits.
MAX_ENUMERATED_VALUES = 16


def declared_states(spec: SignalSpec) -> bool:
    """Whether a signal's layout declares states (an integer without unit, scale or offset:
    gears, modes, flags): only then do its training values bound it. A signal with a unit or
    a scale is a physical quantity; the few values a training drive gave it (a car parked at
    the start: speed 0, pedal 0) say nothing of its range."""
    return spec.scale == 1.0 and spec.offset == 0.0 and not spec.unit


@dataclass(frozen=True, eq=False)
class RangeModel:
    """Learned DLC, byte, counter and signal bounds per known id key (sorted)."""

    keys: np.ndarray  # sorted id keys seen in training
    dlc_low: np.ndarray
    dlc_high: np.ndarray
    byte_low: np.ndarray  # (K, 8) inclusive bounds; only used with auto_byte_fields
    byte_high: np.ndarray
    counter_modulus: np.ndarray  # (K, 24); 0 = not a counter
    counter_step: np.ndarray
    signal_names: tuple[str, ...]
    signal_low: np.ndarray  # learned bounds with margin; NaN = signal not seen in training
    signal_high: np.ndarray
    signal_modulus: np.ndarray  # alive counters among the signals; 0 = not a counter
    signal_step: np.ndarray
    # A frame with at least this many bytes outside their states is flagged; 0 = off, 1 = the
    # paper's per-byte check (learn_byte_states), >8 = off by the cross-validation.
    novel_bytes_min: int = 0


def counter_fields(data: np.ndarray) -> np.ndarray:
    """(N, 24) counter candidates: the 8 bytes, then the 16 nibbles."""
    d = data.astype(np.int16)
    nib = np.empty((d.shape[0], 16), np.int16)
    nib[:, 0::2] = d >> 4
    nib[:, 1::2] = d & 0xF
    return np.concatenate([d, nib], axis=1)


def _learn_counter(values: np.ndarray, prev_values: np.ndarray) -> tuple[int, int]:
    """(modulus, step) if the field behaves as an alive counter, else (0, 0)."""
    if values.shape[0] < MIN_COUNTER_FRAMES or np.unique(values).shape[0] < 4:
        return 0, 0
    top = int(values.max())
    for modulus in sorted({top + 1, 1 << max(top, 1).bit_length()}):
        delta = (values - prev_values) % modulus
        steps, counts = np.unique(delta, return_counts=True)
        best = int(np.argmax(counts))
        if steps[best] != 0 and counts[best] >= COUNTER_CONSISTENCY * delta.shape[0]:
            return modulus, int(steps[best])
    return 0, 0


def _carries(fields: np.ndarray, prev_fields: np.ndarray, f: int, modulus: int) -> bool:
    """Whether counter candidate ``f`` is the low part of a wider value: a neighbouring
    byte changes at most of its wraps (a true alive counter wraps alone)."""
    wraps = fields[:, f] < prev_fields[:, f]
    if wraps.sum() < 2:
        return False
    byte = f if f < 8 else (f - 8) // 2
    for other in (byte - 1, byte + 1):
        if 0 <= other < 8 and other != f:
            changed = fields[wraps, other] != prev_fields[wraps, other]
            if changed.mean() >= 0.5:
                return True
    return False


def byte_bounds(data: np.ndarray, code: np.ndarray, k: int, margin_fraction: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """(K, 8) inclusive byte bounds per id code from frames ``data`` (N, 8): trained min..max
    with a margin for the bytes with at most MAX_ENUMERATED_VALUES values, 0..255 otherwise
    (and for codes without frames)."""
    low = np.zeros((k, 8), np.int64)
    high = np.full((k, 8), 255, np.int64)
    order = np.argsort(code, kind='stable')
    bounds = np.searchsorted(code[order], np.arange(k + 1))
    for c in range(k):
        rows = order[bounds[c] : bounds[c + 1]]
        if rows.shape[0] == 0:
            continue
        d = data[rows].astype(np.int64)
        lo, hi = d.min(axis=0), d.max(axis=0)
        margin = np.ceil(margin_fraction * (hi - lo)).astype(np.int64)
        distinct = np.array([np.unique(d[:, b]).shape[0] for b in range(8)])
        enumerated = distinct <= MAX_ENUMERATED_VALUES
        low[c] = np.where(enumerated, np.maximum(lo - margin, 0), 0)
        high[c] = np.where(enumerated, np.minimum(hi + margin, 255), 255)
    return low, high


def novel_bytes(data: np.ndarray, code: np.ndarray, low: np.ndarray, high: np.ndarray
                ) -> np.ndarray:
    """Per frame, how many of its bytes lie outside their id's bounds (codes >= 0)."""
    d = data.astype(np.int16)  # bounds are 0-255: int16 gathers a quarter of int64's bytes
    return ((d < low.astype(np.int16)[code]) | (d > high.astype(np.int16)[code])).sum(axis=1)


def frame_novelty(feat: Features, model: RangeModel) -> np.ndarray | None:
    """Per frame of ``feat``, its bytes outside the trained states (0 for unknown ids);
    None when the model has no byte-state check."""
    return batch_novelty(feat.key, feat.batch.data, model)


def batch_novelty(key: np.ndarray, data: np.ndarray, model: RangeModel) -> np.ndarray | None:
    """Per frame (id keys, payload bytes), its bytes outside the trained states (0 for
    unknown ids); None when the model has no byte-state check."""
    if not 0 < model.novel_bytes_min <= 8:
        return None
    code = codes(key, model.keys)
    out = np.zeros(code.shape[0], np.int64)
    # Only ids with a trained byte state can have a novel byte (as in ``check``).
    bounded = np.asarray(((model.byte_low > 0) | (model.byte_high < 255)).any(axis=1))
    known = np.nonzero((code >= 0) & bounded[np.maximum(code, 0)])[0]
    out[known] = novel_bytes(data[known], code[known], model.byte_low, model.byte_high)
    return out


def novel_bytes_threshold(data: np.ndarray, key: np.ndarray, fold: np.ndarray,
                          margin_fraction: float) -> int:
    """The trained frame threshold of the byte-state check (module doc): one more than the
    most novel bytes of a held-out benign frame, states fitted on the other folds."""
    if np.unique(fold).shape[0] < 2:
        return 9
    most = 0
    for f in np.unique(fold).tolist():
        held = fold == f
        if held.all():
            continue
        keys = np.unique(key[~held])
        code = codes(key, keys)
        fit = ~held & (code >= 0)
        low, high = byte_bounds(data[fit], code[fit], keys.shape[0], margin_fraction)
        test = held & (code >= 0)
        if test.any():
            most = max(most, int(novel_bytes(data[test], code[test], low, high).max()))
    return most + 1


def calibrate(feat: Features, profile: Profile, byte_states: bool | None = None,
              fold: np.ndarray | None = None) -> RangeModel:
    """DLC range, byte states, counters and signal bounds from benign frames;
    ``byte_states`` overrides whether byte states are learned (None: the profile's choice);
    ``fold`` numbers the training captures, the folds of the byte-state cross-validation
    (None: one capture, the check is off)."""
    cross_validated = byte_states is None and profile.fit.tail and profile.auto_byte_fields
    if byte_states is None:
        byte_states = profile.learn_byte_states
    batch = feat.batch
    keys = np.unique(feat.key)
    code = codes(feat.key, keys)
    k = keys.shape[0]
    dlc_low = np.zeros(k, np.int64)
    dlc_high = np.zeros(k, np.int64)
    byte_low = np.zeros((k, 8), np.int64)
    byte_high = np.full((k, 8), 255, np.int64)
    modulus = np.zeros((k, N_COUNTER_FIELDS), np.int64)
    step = np.zeros((k, N_COUNTER_FIELDS), np.int64)
    fields = counter_fields(batch.data) if profile.auto_byte_fields else None
    order = np.argsort(code, kind='stable')
    bounds = np.searchsorted(code[order], np.arange(k + 1))
    for c in range(k):
        rows = order[bounds[c] : bounds[c + 1]]
        dlc = batch.dlc[rows].astype(np.int64)
        dlc_low[c], dlc_high[c] = dlc.min(), dlc.max()
        if fields is None:
            continue
        with_prev = rows[feat.prev[rows] >= 0]
        cur, before = fields[with_prev], fields[feat.prev[with_prev]]
        for f in range(N_COUNTER_FIELDS):
            modulus[c, f], step[c, f] = _learn_counter(cur[:, f], before[:, f])
            if profile.fit.tail and modulus[c, f] and _carries(cur, before, f, modulus[c, f]):
                modulus[c, f], step[c, f] = 0, 0
    names = tuple(sorted(profile.signals))
    s_low = np.full(len(names), np.nan)
    s_high = np.full(len(names), np.nan)
    s_mod = np.zeros(len(names), np.int64)
    s_step = np.zeros(len(names), np.int64)
    for i, name in enumerate(names):
        spec = profile.signals[name]
        rows, values = decode(batch, spec)
        if rows.shape[0] == 0:
            continue
        if declared_states(spec) and np.unique(values).shape[0] <= MAX_ENUMERATED_VALUES:
            # The states the DBC names are legitimate whether training saw them or not (a
            # drive that starts in P and trains there, then selects D).
            lo = min([float(values.min()), *spec.states])
            hi = max([float(values.max()), *spec.states])
            margin = profile.margin_fraction * (hi - lo) + abs(spec.scale)
            s_low[i], s_high[i] = lo - margin, hi + margin
        prev = feat.prev[rows]
        has = prev >= 0
        if spec.scale == 1.0 and spec.offset == 0.0 and not spec.signed and has.any():
            raw = decode_raw(batch.data[rows[has]], spec)
            raw_prev = decode_raw(batch.data[prev[has]], spec)
            s_mod[i], s_step[i] = _learn_counter(raw, raw_prev)
    novel_min = 0
    if fields is not None and byte_states:
        byte_low, byte_high = byte_bounds(batch.data, code, k, profile.margin_fraction)
        novel_min = 1
        if cross_validated:
            folds = np.zeros(len(batch), np.int64) if fold is None else fold
            novel_min = novel_bytes_threshold(batch.data, feat.key, folds,
                                              profile.margin_fraction)
        if novel_min > 8:
            byte_low, byte_high = np.zeros((k, 8), np.int64), np.full((k, 8), 255, np.int64)
            novel_min = 9
    return RangeModel(keys, dlc_low, dlc_high, byte_low, byte_high, modulus, step,
                      names, s_low, s_high, s_mod, s_step, novel_min)



def _slots(feat: Features, rows: np.ndarray, prev: np.ndarray,
           periodic: PeriodicityModel) -> np.ndarray:
    """Period slots elapsed between each row and its previous frame (1 when aperiodic)."""
    pc = codes(feat.key[rows], periodic.keys)
    ok = (pc >= 0) & periodic.periodic[np.maximum(pc, 0)]
    period = np.where(ok, periodic.period_s[np.maximum(pc, 0)], 1.0)
    gap = (feat.time_ns[rows] - feat.time_ns[prev]) * 1e-9
    slots = np.where(ok, np.rint(gap / np.where(period > 0, period, 1.0)), 1.0)
    return np.clip(slots, 1, 1000).astype(np.int16)


def check(feat: Features, model: RangeModel, profile: Profile,
          periodic: PeriodicityModel | None = None) -> AlertColumns:
    """DLC, byte-state, counter and signal-bound alerts."""
    out = AlertBuilder(RULE_RANGE)
    batch = feat.batch
    code = codes(feat.key, model.keys)
    known = np.nonzero(code >= 0)[0]
    kc = code[known]
    dlc = batch.dlc[known].astype(np.int64)
    bad = (dlc < model.dlc_low[kc]) | (dlc > model.dlc_high[kc])
    out.add(known[bad], dlc[bad], model.dlc_high[kc[bad]], SEVERITY_MEDIUM, 'dlc')
    if profile.auto_byte_fields and known.shape[0]:
        # Only ids with a trained byte state; a frame counts its bytes outside them.
        need = model.novel_bytes_min
        bounded = np.asarray(((model.byte_low > 0) | (model.byte_high < 255)).any(axis=1))
        sel = bounded[kc]
        rows_b, kb = known[sel], kc[sel]
        if 0 < need <= 8 and rows_b.shape[0]:
            novel = novel_bytes(batch.data[rows_b], kb, model.byte_low, model.byte_high)
            hit = novel >= need
            out.add(rows_b[hit], novel[hit].astype(float), float(need), SEVERITY_MEDIUM,
                    'bytes outside trained states [1]')
        # Counter continuity against the previous frame of the same id.
        # Only frames of ids that have a counter, in int16 (fields are at most 8 bits).
        has_counter = np.asarray((model.counter_modulus > 0).any(axis=1))
        prev = feat.prev[known]
        sel = (prev >= 0) & has_counter[kc]
        rows, pc = known[sel], prev[sel]
        if rows.shape[0]:
            mod = model.counter_modulus[code[rows]].astype(np.int16)
            step = model.counter_step[code[rows]].astype(np.int16)
            cur = counter_fields(batch.data[rows])
            before = counter_fields(batch.data[pc])
            safe = np.where(mod > 0, mod, np.int16(1))
            if profile.fit.tail and periodic is not None:
                step = step * _slots(feat, rows, pc, periodic)[:, None]
            miss = np.where(mod > 0, (cur - before - step) % safe, np.int16(0))
            jump = miss.max(axis=1).astype(np.int64)
            hit = jump > 0
            out.add(rows[hit], jump[hit], 0.0, SEVERITY_MEDIUM, 'alive counter jump [1]')
    for i, name in enumerate(model.signal_names):
        spec = profile.signals.get(name)
        if spec is None:
            continue
        rows, values = decode(batch, spec)
        if spec.minimum is not None and spec.maximum is not None and spec.maximum > spec.minimum:
            dev = np.maximum(spec.minimum - values, values - spec.maximum)
            hit = dev > 0
            out.add(rows[hit], dev[hit], 0.0, SEVERITY_HIGH, f'{name} outside DBC range')
        if np.isfinite(model.signal_low[i]):
            dev = np.maximum(model.signal_low[i] - values, values - model.signal_high[i])
            hit = dev > 0
            out.add(rows[hit], dev[hit], 0.0, SEVERITY_LOW, f'{name} outside trained range')
        if model.signal_modulus[i] > 0:
            prev = feat.prev[rows]
            has = prev >= 0
            raw = decode_raw(batch.data[rows[has]], spec)
            raw_prev = decode_raw(batch.data[prev[has]], spec)
            miss = (raw - raw_prev - model.signal_step[i]) % model.signal_modulus[i]
            hit = miss > 0
            out.add(rows[has][hit], miss[hit], 0.0, SEVERITY_MEDIUM, f'{name} counter jump')
    return out.build()
