"""Alive counters of one id: position, width, step and wrap, found from consecutive frames.

A counter's lowest changing bit flips on (nearly) every frame, so the lowest bit of a field is
taken among the bits that flip on at least ``LSB_FLIP_RATE`` of consecutive frames; widths 2..8
bits inside that byte are tried (and 16-bit little- and big-endian byte pairs where a whole
byte counts and carries into its neighbour). A field is a counter with modulo M and step s if
(value - previous value) mod M equals s, or s x the grid slots elapsed (a frame the logger
missed), on at least ``CONSISTENCY`` of the frames; M is 2**width or the field's maximum + 1
(AUTOSAR E2E profile 1 counts 0..14). The widest consistent field wins: a wider one that takes
in other bits breaks at the wraps (constant bits above it do not, so the reported width is
that of the wrap: the bits of modulo - 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simdat_ids.rules.range_rule import COUNTER_CONSISTENCY, MIN_COUNTER_FRAMES

CONSISTENCY = COUNTER_CONSISTENCY
"""Share of frames that must advance as the counter does (the range rule's own figure)."""
LSB_FLIP_RATE = 0.9
MIN_DISTINCT = 4


@dataclass(frozen=True)
class CounterFinding:
    """An alive counter: bits ``start_bit`` .. + ``width`` - 1 of the payload.

    ``start_bit`` is the least significant bit in DBC little-endian numbering (byte x 8 + bit);
    a 16-bit counter spans its low byte and the next (little-endian) or previous byte
    (``big_endian``, Motorola order). The counter
    advances by ``step`` modulo ``modulo`` per frame; ``consistency`` is the share of frames
    that did (frames checked: ``frames``).
    """

    start_bit: int
    width: int
    big_endian: bool
    modulo: int
    step: int
    consistency: float
    frames: int
    values_seen: int


def _bits_flipping(data: np.ndarray) -> np.ndarray:
    """(8, 8) share of consecutive frames in which byte b bit l flips."""
    change = data[1:] ^ data[:-1]
    bits = np.unpackbits(change[:, :, None], axis=2, bitorder='little')
    return bits.mean(axis=0)


def _test(values: np.ndarray, slots: np.ndarray, modulo: int
          ) -> tuple[int, float] | None:
    """(step, consistency) of a field as a counter mod ``modulo``, or None."""
    delta = (values[1:] - values[:-1]) % modulo
    one = slots == 1
    if not np.any(one):
        return None
    steps, counts = np.unique(delta[one], return_counts=True)
    step = int(steps[np.argmax(counts)])
    if step == 0:
        return None
    good = (delta == step) | (delta == (step * slots) % modulo)
    return step, float(np.mean(good))


def _best_modulo(values: np.ndarray, slots: np.ndarray, width: int
                 ) -> tuple[int, int, float] | None:
    top = int(values.max())
    if np.unique(values).shape[0] < MIN_DISTINCT:
        return None
    best = None
    for modulo in sorted({1 << width, top + 1}):
        if modulo < MIN_DISTINCT or modulo > 1 << width:
            continue
        got = _test(values, slots, modulo)
        if got is not None and got[1] >= CONSISTENCY and (best is None or got[1] > best[2]):
            best = (modulo, got[0], got[1])
    return best


def find_counter(data: np.ndarray, dlc: int, slots: np.ndarray,
                 skip_bits: tuple[int, int] | None = None) -> CounterFinding | None:
    """The alive counter of an id's frames ``data`` (N, 8) with DLC ``dlc``, or None.

    ``slots[i]`` is the number of grid slots between frame i and i + 1 (1 without a grid);
    ``skip_bits`` = (byte, bit mask): the checksum's bits, which no counter may use.
    """
    n = data.shape[0]
    if n < MIN_COUNTER_FRAMES or dlc == 0:
        return None
    flips = _bits_flipping(data)
    found: list[CounterFinding] = []
    d = data.astype(np.int64)
    for byte in range(dlc):
        taken = skip_bits[1] if skip_bits is not None and skip_bits[0] == byte else 0
        for lsb in (int(b) for b in np.nonzero(flips[byte] >= LSB_FLIP_RATE)[0]):
            best = None
            for width in range(2, 9 - lsb):
                if ((1 << width) - 1) << lsb & taken:
                    break
                values = (d[:, byte] >> lsb) & ((1 << width) - 1)
                got = _best_modulo(values, slots, width)
                if got is not None:
                    best = (width, got, values)
            if best is None:
                continue
            width, (modulo, step, share), values = best
            # Constant bits above the counter fit too; the counter is as wide as its wrap.
            width = max(2, min(width, (modulo - 1).bit_length()))
            finding = CounterFinding(byte * 8 + lsb, width, False, modulo, step, share, n,
                                     int(np.unique(values).shape[0]))
            if width == 8 and modulo == 256:
                finding = _wide(d, byte, slots, n) or finding
            found.append(finding)
    if not found:
        return None
    # The widest, then most consistent, then lowest-placed counter.
    return sorted(found, key=lambda c: (-c.width, -c.consistency, c.start_bit))[0]


def _wide(d: np.ndarray, byte: int, slots: np.ndarray, n: int) -> CounterFinding | None:
    """A 16-bit counter whose low byte is ``byte`` (little- or big-endian pair), or None."""
    for high, big in ((byte + 1, False), (byte - 1, True)):
        if not 0 <= high < 8 or np.unique(d[:, high]).shape[0] < 2:
            continue
        values = d[:, byte] + (d[:, high] << 8)
        got = _test(values, slots, 1 << 16)
        if got is not None and got[1] >= CONSISTENCY:
            return CounterFinding(byte * 8, 16, big, 1 << 16, got[0], got[1], n,
                                  int(np.unique(values).shape[0]))
    return None
