"""Checksums of one id, found by testing known schemes on its frames.

Schemes tried, per candidate checksum byte k (the last byte first):

- ``toyota``: (DLC + id bytes + every byte but the last) mod 256 in the last byte;
- ``honda``: the 4-bit nibble sum in the low nibble of the last byte (``rules/integrity.py``
  has both, as opendbc's packers compute them);
- CRC-8 with **any** of the 256 polynomials, MSB- or LSB-first, over the bytes before k or all
  bytes but k, with any init / data ID / final XOR. A CRC without its init and final XOR is
  linear, so with init 0 the CRC of the covered bytes differs from byte k by one constant if and
  only if the polynomial is right; that constant holds init, data ID prefix and final XOR.
  All 256 x 2 x 2 variants run at once, table-driven over numpy, on a sample of
  ``SEARCH_ROWS`` distinct payloads, and the survivors are verified on every frame. A survivor
  with poly 0x1D MSB-first is named: ``crc8_sae_j1850`` (init 0xFF, final XOR 0xFF, no data
  ID) or ``autosar_e2e_p1`` (the same CRC over a 16-bit data ID, low byte then high byte,
  first: the simulator's ``can/e2e.py``), with every data ID that gives the constant (a CRC-8
  cannot tell 256 of the 65536 apart; the frame id is preferred when it is one of them);
  any other survivor is ``crc8`` with its polynomial and constant. The same search is repeated
  with one constant byte *after* the covered ones (a data ID appended, as E2E profile 2 does
  with a fixed data ID; not its per-counter data-ID list). Exactly one variant must
  fit: when several do, byte k is a linear function of the others (a copy of another byte,
  as four equal wheel speeds give), not a CRC the frames can name.
- ``additive`` / ``xor``: byte k = (sum / xor of the other bytes + a constant) mod 256, tried
  only where the CRC search did not find byte k degenerate.

A scheme counts only when at least ``MIN_MATCH`` of the frames match and the covered bytes take
at least ``MIN_DISTINCT`` distinct values (constant payloads fit anything).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from simdat_ids.detection.frames import EXTENDED_KEY_BIT

SEARCH_ROWS = 64
MIN_DISTINCT = 8
MIN_MATCH = 0.99
J1850_POLY = 0x1D


@dataclass(frozen=True)
class ChecksumFinding:
    """A checksum in byte ``byte`` (or its low nibble, for honda) of an id.

    ``scheme``: toyota, honda, crc8_sae_j1850, autosar_e2e_p1, crc8, additive or xor.
    ``covered`` lists the payload bytes it is computed over, ``poly`` / ``reflected`` /
    ``constant`` describe a CRC-8 (constant = CRC register offset: init, data ID and final XOR
    together) or the additive / xor constant; ``data_ids`` the E2E data IDs consistent with it
    (at most 16 listed, ``data_id_count`` in all); ``match`` the share of ``frames`` that
    verify; ``variants`` how many (poly, bit order) pairs fitted the search sample.
    """

    scheme: str
    byte: int
    covered: tuple[int, ...]
    match: float
    frames: int
    poly: int | None = None
    reflected: bool = False
    constant: int | None = None
    data_ids: tuple[int, ...] = ()
    data_id_count: int = 0
    variants: int = 1
    suffix: int = 0
    """Constant bytes after the covered ones (an appended data ID, AUTOSAR E2E profile 2 style
    with one data ID); 0 when the constant comes first (init, a prefixed data ID)."""

    @property
    def bits(self) -> tuple[int, int]:
        """(byte, bit mask) the checksum occupies (the low nibble for honda)."""
        return self.byte, 0x0F if self.scheme == 'honda' else 0xFF


@lru_cache(maxsize=1)
def _tables() -> np.ndarray:
    """(256 polys, 256 bytes) MSB-first CRC-8 tables."""
    poly = np.arange(256, dtype=np.int64)[:, None]
    crc = np.broadcast_to(np.arange(256, dtype=np.int64)[None, :], (256, 256)).copy()
    for _ in range(8):
        top = (crc & 0x80) != 0
        crc = np.where(top, ((crc << 1) ^ poly) & 0xFF, (crc << 1) & 0xFF)
    return crc.astype(np.uint8)


@lru_cache(maxsize=1)
def _reverse() -> np.ndarray:
    b = np.arange(256, dtype=np.uint8)
    return np.unpackbits(b[:, None], axis=1, bitorder='little').dot(
        1 << np.arange(7, -1, -1)).astype(np.uint8)


def crc8(data: np.ndarray, poly: int, start: int | np.ndarray = 0) -> np.ndarray:
    """MSB-first CRC-8 register after ``data`` (N, m) from ``start`` (no final XOR)."""
    table = _tables()[poly]
    crc = np.broadcast_to(np.asarray(start, np.uint8), (data.shape[0],)).copy()
    for col in range(data.shape[1]):
        crc = table[crc ^ data[:, col]]
    return crc


def _crc_all_polys(data: np.ndarray) -> np.ndarray:
    """(256, N) CRC-8 register of every row with init 0 under every polynomial."""
    tables = _tables()
    rows = np.arange(256)[:, None]
    crc = np.zeros((256, data.shape[0]), np.uint8)
    for col in range(data.shape[1]):
        crc = tables[rows, crc ^ data[None, :, col]]
    return crc


def _id_bytes_sum(frame_id: int, bits: int) -> int:
    total, mask = 0, (1 << bits) - 1
    while frame_id:
        total += frame_id & mask
        frame_id >>= bits
    return total


def _toyota(key: int, data: np.ndarray, dlc: int) -> np.ndarray:
    body = data[:, : dlc - 1].astype(np.int64).sum(axis=1)
    return ((dlc + _id_bytes_sum(key & ~EXTENDED_KEY_BIT, 8) + body) & 0xFF) == data[:, dlc - 1]


def _honda(key: int, data: np.ndarray, dlc: int) -> np.ndarray:
    d = data[:, :dlc].astype(np.int64)
    nib = (d & 0xF) + (d >> 4)
    nib[:, dlc - 1] = d[:, dlc - 1] >> 4
    s = 8 - (_id_bytes_sum(key & ~EXTENDED_KEY_BIT, 4) + nib.sum(axis=1))
    if key & EXTENDED_KEY_BIT:
        s += 3
    return (s & 0xF) == (d[:, dlc - 1] & 0xF)


def _coverages(k: int, dlc: int) -> list[tuple[int, ...]]:
    before = tuple(range(k))
    others = tuple(b for b in range(dlc) if b != k)
    out = [c for c in (before, others) if len(c) >= 1]
    return list(dict.fromkeys(out))


def _distinct(data: np.ndarray, cols: tuple[int, ...]) -> int:
    return int(np.unique(data[:, list(cols)], axis=0).shape[0])


def _e2e_data_ids(key: int, poly: int, n_covered: int, constant: int) -> tuple[int, ...]:
    """Data IDs d (16 bit) with CRC(0xFF; d low, d high, n zero bytes) ^ 0xFF == constant."""
    ids = np.arange(1 << 16, dtype=np.int64)
    pair = np.stack([ids & 0xFF, ids >> 8], axis=1).astype(np.uint8)
    state = crc8(pair, poly, 0xFF)
    zeros = np.zeros((1 << 16, n_covered), np.uint8)
    reg = crc8(zeros, poly, state) if n_covered else state
    match = ids[(reg ^ 0xFF) == constant]
    frame_id = (key & ~EXTENDED_KEY_BIT) & 0xFFFF
    preferred = [frame_id] if frame_id in set(match.tolist()) else []
    return tuple(preferred + [int(i) for i in match if int(i) != frame_id])


def _unique_rows(data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct payloads (M, 8) in a fixed order and how many frames carry each."""
    packed = np.ascontiguousarray(data.astype(np.uint8)).view('<u8').ravel()
    values, counts = np.unique(packed, return_counts=True)
    return values.view(np.uint8).reshape(-1, 8), counts


def _share(ok: np.ndarray, weight: np.ndarray) -> float:
    return float(weight[ok].sum() / weight.sum())


def _spread_sample(rows: np.ndarray) -> np.ndarray:
    """At most SEARCH_ROWS distinct rows spread over the sorted set (not its first ones)."""
    uniq = np.unique(rows, axis=0)
    if uniq.shape[0] <= SEARCH_ROWS:
        return uniq
    return uniq[np.linspace(0, uniq.shape[0] - 1, SEARCH_ROWS).astype(np.int64)]


def _crc_search(key: int, data: np.ndarray, weight: np.ndarray, k: int,
                cols: tuple[int, ...], suffix: int = 0) -> tuple[ChecksumFinding | None, bool]:
    """The CRC-8 in byte k over ``cols`` (then ``suffix`` constant bytes, e.g. an appended data
    ID), and whether byte k is degenerate (several linear functions of the covered bytes fit)."""
    sample = _spread_sample(data[:, list(cols) + [k]])
    covered, observed = _with_suffix(sample[:, :-1], suffix), sample[:, -1]
    rev = _reverse()
    fits: list[tuple[int, bool, int]] = []
    for reflected in (False, True):
        c_in = rev[covered] if reflected else covered
        obs = rev[observed] if reflected else observed
        offset = _crc_all_polys(c_in) ^ obs[None, :]
        same = np.all(offset == offset[:, :1], axis=1)
        fits += [(int(p), reflected, int(offset[p, 0])) for p in np.nonzero(same)[0]]
    fits = [f for f in fits if f[0] != 0]  # poly 0: the CRC is a constant byte
    if len(fits) != 1:
        # None, or several: byte k is some linear function of the others (a copy, a
        # parity), which a CRC of varied data is not; the sample cannot name a polynomial.
        return None, len(fits) > 1
    fits.sort(key=lambda f: (f[0] != J1850_POLY or f[1], f[1], f[0]))
    poly, reflected, constant = fits[0]
    c_in = _with_suffix(data[:, list(cols)], suffix)
    obs = data[:, k]
    if reflected:
        c_in, obs = _reverse()[c_in], _reverse()[obs]
    match = _share((crc8(c_in, poly) ^ constant) == obs, weight)
    if match < MIN_MATCH:
        return None, False
    scheme, count = 'crc8', 0
    ids: tuple[int, ...] = ()
    if poly == J1850_POLY and not reflected and not suffix:
        plain = int(crc8(np.zeros((1, len(cols)), np.uint8), poly, 0xFF)[0]) ^ 0xFF
        if plain == constant:
            scheme = 'crc8_sae_j1850'
        else:
            all_ids = _e2e_data_ids(key, poly, len(cols), constant)
            if all_ids:
                scheme, ids, count = 'autosar_e2e_p1', all_ids[:16], len(all_ids)
    return ChecksumFinding(scheme, k, cols, match, int(weight.sum()), poly, reflected,
                           constant, ids, count, len(fits), suffix), False


def _with_suffix(rows: np.ndarray, suffix: int) -> np.ndarray:
    """Rows with ``suffix`` zero bytes appended (a constant after the data shifts the CRC
    register through that many more steps; its value joins the constant)."""
    if not suffix:
        return rows
    return np.concatenate([rows, np.zeros((rows.shape[0], suffix), np.uint8)], axis=1)


def _arith(data: np.ndarray, weight: np.ndarray, k: int, cols: tuple[int, ...]
           ) -> ChecksumFinding | None:
    d = data.astype(np.int64)
    n = int(weight.sum())
    for scheme, value in (('additive', d[:, list(cols)].sum(axis=1) & 0xFF),
                          ('xor', np.bitwise_xor.reduce(d[:, list(cols)], axis=1))):
        offset = ((d[:, k] - value) & 0xFF) if scheme == 'additive' else d[:, k] ^ value
        counts = np.bincount(offset, weights=weight, minlength=256)
        best = int(np.argmax(counts))
        if counts[best] >= MIN_MATCH * n:
            return ChecksumFinding(scheme, k, cols, float(counts[best] / n), n, constant=best)
    return None


def find_checksum(key: int, data: np.ndarray, dlc: int) -> ChecksumFinding | None:
    """The checksum of an id's frames ``data`` (N, 8), all of DLC ``dlc``, or None."""
    n = int(data.shape[0])
    if n == 0 or dlc < 2:
        return None
    rows, weight = _unique_rows(data)
    if rows.shape[0] < MIN_DISTINCT:
        return None
    for scheme, test in (('toyota', _toyota), ('honda', _honda)):
        share = _share(test(key, rows, dlc), weight)
        if share >= MIN_MATCH:
            return ChecksumFinding(scheme, dlc - 1, tuple(range(dlc - 1)), share, n)
    for k in [dlc - 1] + list(range(dlc - 1)):
        if np.unique(rows[:, k]).shape[0] < MIN_DISTINCT // 2:
            continue
        for cols in _coverages(k, dlc):
            if _distinct(rows, cols) < MIN_DISTINCT:
                continue
            found, degenerate = _crc_search(key, rows, weight, k, cols)
            if found is None and not degenerate:
                found, degenerate = _crc_search(key, rows, weight, k, cols, suffix=1)
            if found is None and not degenerate:
                found = _arith(rows, weight, k, cols)
            if found is not None:
                return found
    return None
