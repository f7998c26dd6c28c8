"""Vectorised signal decoding (DBC bit layouts) over a FrameBatch."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simdat_ids.detection.frames import FrameBatch

# Factors that turn a DBC unit into SI; unknown units stay as they are (factor 1).
SI_FACTORS = {
    'km/h': 1 / 3.6,
    'rpm': 2 * math.pi / 60,
    'kpa': 1e3,
    'bar': 1e5,
    'deg': math.pi / 180,
}


@dataclass(frozen=True)
class SignalSpec:
    """One signal in DBC conventions.

    ``start_bit`` is the DBC start bit: the LSB for little endian (Intel), the MSB in the
    sawtooth numbering for big endian (Motorola). Decoded values are ``raw * scale + offset``
    in ``unit``; ``si_factor`` converts them to SI.
    """

    name: str
    frame_key: int
    start_bit: int
    length: int
    big_endian: bool
    signed: bool
    scale: float
    offset: float
    minimum: float | None
    maximum: float | None
    unit: str
    states: tuple[float, ...] = ()  # the values the DBC's value table names (VAL_), sorted

    @property
    def si_factor(self) -> float:
        """Factor from the signal's unit to SI (1 for unknown units)."""
        return SI_FACTORS.get(self.unit.lower(), 1.0)

    @property
    def big_endian_shift(self) -> int:
        """Big endian: the signal's right shift in the payload read as one big-endian 64-bit
        word (its sawtooth start bit is the MSB)."""
        msb = (self.start_bit // 8) * 8 + (7 - self.start_bit % 8)
        return 64 - msb - self.length

    @property
    def bytes_needed(self) -> int:
        """Payload bytes a frame needs to carry the whole signal."""
        if self.big_endian:
            return (64 - self.big_endian_shift + 7) // 8
        return (self.start_bit + self.length + 7) // 8


def decode_raw(data: np.ndarray, spec: SignalSpec) -> np.ndarray:
    """Raw integer values (int64) of ``spec`` in rows of ``data`` (M, 8)."""
    mask = np.uint64((1 << spec.length) - 1)
    if spec.big_endian:
        word = data.astype(np.uint64)
        packed = np.zeros(data.shape[0], np.uint64)
        for k in range(8):
            packed = (packed << np.uint64(8)) | word[:, k]
        shift = np.uint64(spec.big_endian_shift)
    else:
        packed = np.ascontiguousarray(data).view('<u8').reshape(-1)
        shift = np.uint64(spec.start_bit)
    raw = ((packed >> shift) & mask).astype(np.int64)
    if spec.signed:
        sign = np.int64(1 << (spec.length - 1))
        raw = np.where(raw >= sign, raw - (sign << np.int64(1)), raw)
    return raw


def encode_raw(payload: bytes, spec: SignalSpec, raw: int) -> bytes:
    """``payload`` (8 bytes) with ``spec``'s bits set to ``raw`` (two's complement if signed)
    and every other bit kept: the inverse of ``decode_raw``."""
    mask = (1 << spec.length) - 1
    value = raw & mask
    if spec.big_endian:
        shift = spec.big_endian_shift
        word = int.from_bytes(payload, 'big')
        return ((word & ~(mask << shift)) | (value << shift)).to_bytes(8, 'big')
    word = int.from_bytes(payload, 'little')
    word = (word & ~(mask << spec.start_bit)) | (value << spec.start_bit)
    return word.to_bytes(8, 'little')


def decode(batch: FrameBatch, spec: SignalSpec) -> tuple[np.ndarray, np.ndarray]:
    """Frame indices carrying ``spec`` and the physical values there (unit of the spec).

    Decoded once per batch and signal (every rule reads the same signals; the arrays
    returned are read-only)."""
    memo = batch.derived
    # Keyed by identity (hashing the spec's fields costs more than decoding a few rows); the
    # spec kept in the entry makes a recycled id miss instead of hit.
    got = memo.get(id(spec))
    if got is None or got[0] is not spec:
        rows = batch.rows_of_key(spec.frame_key)
        rows = rows[batch.dlc[rows] >= spec.bytes_needed]
        values = decode_raw(batch.data[rows], spec) * spec.scale + spec.offset
        rows.setflags(write=False)
        values.setflags(write=False)
        got = memo[id(spec)] = (spec, rows, values)
    return got[1], got[2]
