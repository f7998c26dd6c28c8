"""Exact on-wire length of classic CAN 2.0 data frames (ISO 11898-1), stuff bits included.

A data frame is, in bus order::

    SOF | ID[10:0] RTR | IDE r0 DLC[3:0] | DATA | CRC[14:0] | CRC-del ACK ACK-del | EOF(7) | IFS(3)
    SOF | ID[28:18] SRR IDE ID[17:0] RTR | r1 r0 DLC[3:0] | DATA | CRC ...            (extended)

Bit stuffing covers SOF up to the last bit of the CRC sequence: after five equal bits the
transmitter inserts one complementary bit, and that stuff bit counts towards the next run. A
stuff bit that falls due after the last CRC bit is inserted too (it precedes the recessive CRC
delimiter). The CRC-15 (poly 0x4599, init 0) runs over the unstuffed bits SOF..DATA.

Lengths include the 3-bit intermission, as in Linux ``can_frame_bits()`` and Davis et al.
(2007): 8 data bytes give 111 bits without stuffing and at most 135 (standard) or 131 / 160
(extended). That upper bound, ``floor((g + 8n - 1) / 4)`` stuff bits, is not reached by real
frames (the fixed control bits and the CRC break the worst-case pattern); it remains a bound.

Everything here is pure. ``data_frame_bits`` keeps the header part per (ID, DLC, IDE); the
forensic bus keeps its own bounded cache of lengths by content (forensic_bus._MAX_PAYLOADS),
because it asks for the same lengths again and again.
"""

from __future__ import annotations

import struct
from array import array
from typing import NamedTuple

import numpy as np

from simdat_vehicle.can.frame import CanFrame

CRC15_POLY = 0x4599
CRC15_MASK = 0x7FFF
CRC_BITS = 15
# CRC delimiter, ACK slot, ACK delimiter, EOF (7), intermission (3): never stuffed.
TRAILER_BITS = 1 + 1 + 1 + 7 + 3
INTERMISSION_BITS = 3
# Unstuffed SOF..DLC: 1 + 11 + 1 + 1 + 1 + 4 (standard); 1 + 11 + 1 + 1 + 18 + 1 + 1 + 1 + 4.
HEADER_BITS_STANDARD = 19
HEADER_BITS_EXTENDED = 39
# g of Davis et al. (2007): stuffable bits of a frame apart from its data field.
OVERHEAD_BITS_STANDARD = HEADER_BITS_STANDARD + CRC_BITS  # 34
OVERHEAD_BITS_EXTENDED = HEADER_BITS_EXTENDED + CRC_BITS  # 54


def _crc15_bits(value: int, width: int, crc: int = 0) -> int:
    """Feed ``width`` bits of ``value`` (MSB first) into the CRC-15 register."""
    for shift in range(width - 1, -1, -1):
        feedback = ((value >> shift) & 1) ^ (crc >> 14)
        crc = (crc << 1) & CRC15_MASK
        if feedback:
            crc ^= CRC15_POLY
    return crc


def _make_crc15_table() -> tuple[int, ...]:
    return tuple(_crc15_bits(0, 8, byte << 7) for byte in range(256))


_CRC15_TABLE = _make_crc15_table()


def crc15(value: int, width: int, crc: int = 0) -> int:
    """CRC-15/CAN of the ``width`` MSB-first bits of ``value`` (reveng check: 0x059E)."""
    head = width % 8
    crc = _crc15_bits(value >> (width - head), head, crc)
    for shift in range(width - head - 8, -1, -8):
        crc = ((crc << 8) & CRC15_MASK) ^ _CRC15_TABLE[((crc >> 7) ^ (value >> shift)) & 0xFF]
    return crc


def _header(arbitration_id: int, dlc: int, is_extended_id: bool) -> tuple[int, int]:
    """Unstuffed SOF..DLC of a data frame as (bits MSB first, width)."""
    if is_extended_id:
        base, ext = arbitration_id >> 18, arbitration_id & 0x3FFFF
        # SOF=0 | base | SRR=1 IDE=1 | ext | RTR=0 r1=0 r0=0 | DLC
        value = (((((base << 2) | 0b11) << 18 | ext) << 3) << 4) | dlc
        return value, HEADER_BITS_EXTENDED
    # SOF=0 | ID | RTR=0 IDE=0 r0=0 | DLC
    return (((arbitration_id << 3) << 4) | dlc), HEADER_BITS_STANDARD


def frame_bit_stream(arbitration_id: int, data: bytes,
                     is_extended_id: bool = False) -> tuple[int, int]:
    """Unstuffed SOF..end of CRC of a data frame as (bits MSB first, width)."""
    header, header_bits = _header(arbitration_id, len(data), is_extended_id)
    width = header_bits + 8 * len(data)
    value = (header << (8 * len(data))) | int.from_bytes(data, 'big')
    return (value << CRC_BITS) | crc15(value, width), width + CRC_BITS


def _stuff_step(run: int, last: int, bit: int) -> tuple[int, int, int]:
    """One bit through the stuffing automaton: (run, last, stuff bits inserted)."""
    run, last = (run + 1, last) if bit == last and run else (1, bit)
    if run == 5:
        return 1, bit ^ 1, 1  # the stuff bit starts the next run
    return run, last, 0


def _make_stuff_table(width: int) -> tuple[tuple[int, int], ...]:
    """(state << width | chunk) -> (state', stuff bits), state = run << 1 | last_bit.

    run is 1..4 once a bit has been seen (a run of 5 is stuffed at once), 0 at SOF.
    """
    table = []
    for state in range(10):
        for chunk in range(1 << width):
            run, last, stuffed = state >> 1, state & 1, 0
            for shift in range(width - 1, -1, -1):
                run, last, extra = _stuff_step(run, last, (chunk >> shift) & 1)
                stuffed += extra
            table.append(((run << 1) | last, stuffed))
    return tuple(table)


_STUFF8 = _make_stuff_table(8)
_STUFF7 = _make_stuff_table(7)


def stuff_bit_count(value: int, width: int) -> int:
    """Number of stuff bits a transmitter inserts into ``width`` MSB-first bits of ``value``."""
    run, last, stuffed = 0, 0, 0
    for shift in range(width - 1, -1, -1):
        run, last, extra = _stuff_step(run, last, (value >> shift) & 1)
        stuffed += extra
    return stuffed


def _shift_bytes(crc: int, count: int) -> int:
    """The CRC-15 register after ``count`` zero bytes: crc * x^(8 count) mod P."""
    for _ in range(count):
        crc = ((crc << 8) & CRC15_MASK) ^ _CRC15_TABLE[(crc >> 7) & 0xFF]
    return crc


# The CRC is linear: the register after DATA is the header's register shifted over the data
# plus, for each data byte, that byte's CRC shifted over the bytes after it. _CRC15_AT[n][i]
# is that table for byte i of n (one lookup and one XOR per byte instead of a shift register).
_CRC15_SHIFTED = [_CRC15_TABLE]
for _ in range(7):
    _CRC15_SHIFTED.append(tuple(_shift_bytes(crc, 1) for crc in _CRC15_SHIFTED[-1]))
_CRC15_AT = tuple(tuple(_CRC15_SHIFTED[dlc - 1 - position] for position in range(dlc))
                  for dlc in range(9))

# Fast exact length, 16 bits at a time (the hot path of the forensic bus). After the header
# the stuffing automaton is in one of 8 states, s = (run - 1) * 2 + last bit (run 1..4: SOF
# starts a run, a run of 5 is stuffed at once). _STUFF16[s << 16 | chunk] is
# stuff bits * 8 + the state after 16 MSB-first bits (< 40: bytes hold it, 512 kB, and stay
# in cache; tuples of ints did not), _STUFF15 / _STUFF8_COUNT the same after the 15 CRC
# bits / one byte. _CRC15_PAIR[m][hi << 8 | lo] is the CRC of two data bytes followed by m
# more bytes.


def _stuff_tables() -> tuple[bytes, bytes, bytes]:
    """_STUFF16, _STUFF15, _STUFF8_COUNT from the per-byte automaton tables, with numpy."""
    eight, seven = (np.array(table, dtype=np.uint8).reshape(10, -1, 2)
                    for table in (_STUFF8, _STUFF7))
    # stuff bits * 8 + 8-state after, from every 10-state
    step8, step7 = (table[..., 1] * 8 + table[..., 0] - 2 for table in (eight, seven))
    after, first = eight[2:, :, 0], step8[2:] & 0xF8  # from s = 10-state - 2, one byte
    wide, fifteen = (first[..., None] + second[after] for second in (step8, step7))
    return wide.tobytes(), fifteen.tobytes(), step8[2:].tobytes()


_STUFF16, _STUFF15, _STUFF8_COUNT = _stuff_tables()
_SHIFTED = [np.array(table, dtype=np.uint16) for table in _CRC15_SHIFTED]
_CRC15_PAIR = tuple(array('H', np.bitwise_xor.outer(_SHIFTED[m + 1], _SHIFTED[m]).tobytes())
                    for m in range(7))
_PAIR6, _PAIR4, _PAIR2, _PAIR0 = (_CRC15_PAIR[m] for m in (6, 4, 2, 0))
_UNPACK8 = struct.Struct('>4H').unpack
LENGTH8_TABLES = (_UNPACK8, _PAIR6, _PAIR4, _PAIR2, _PAIR0, _STUFF16, _STUFF15)
"""What ``bits_after_header`` reads for 8 data bytes, for the forensic bus that inlines it."""


class HeaderState(NamedTuple):
    """A data frame's state after SOF..DLC, shared by every frame with its ID and DLC."""

    crc: int
    """The CRC-15 register of the header, shifted over ``dlc`` zero data bytes."""
    state: int
    """Stuffing automaton after the header: (run - 1) * 2 + last bit."""
    fixed_bits: int
    """Every bit but the stuff bits of data and CRC: header incl. its stuff bits, data, CRC,
    delimiters, ACK, EOF and intermission."""


def header_state(arbitration_id: int, dlc: int, is_extended_id: bool) -> HeaderState:
    """The header part of ``data_frame_bits`` (callers cache it per ID, DLC and IDE)."""
    header, width = _header(arbitration_id, dlc, is_extended_id)
    run, last, stuffed = 0, 0, 0
    for shift in range(width - 1, -1, -1):
        run, last, extra = _stuff_step(run, last, (header >> shift) & 1)
        stuffed += extra
    fixed_bits = width + 8 * dlc + CRC_BITS + TRAILER_BITS + stuffed
    return HeaderState(_shift_bytes(crc15(header, width), dlc), (run - 1) * 2 + last,
                       fixed_bits)


def bits_after_header(header: HeaderState, data: bytes) -> int:
    """Exact length in bits of the frame with ``header`` (its ID and DLC) and ``data``.

    8 data bytes: 4 CRC and 5 stuffing lookups (16-bit chunks, then the 15 CRC bits);
    other lengths byte by byte.
    """
    crc, state, bits = header
    if len(data) == 8:
        a, b, c, d = _UNPACK8(data)
        crc ^= _PAIR6[a] ^ _PAIR4[b] ^ _PAIR2[c] ^ _PAIR0[d]
        stuff = _STUFF16
        step = stuff[state << 16 | a]
        bits += step >> 3
        step = stuff[(step & 7) << 16 | b]
        bits += step >> 3
        step = stuff[(step & 7) << 16 | c]
        bits += step >> 3
        step = stuff[(step & 7) << 16 | d]
        return bits + (step >> 3) + (_STUFF15[(step & 7) << 15 | crc] >> 3)
    stuff = _STUFF8_COUNT
    for table, byte in zip(_CRC15_AT[len(data)], data, strict=True):
        crc ^= table[byte]
        step = stuff[state << 8 | byte]
        bits += step >> 3
        state = step & 7
    return bits + (_STUFF15[state << 15 | crc] >> 3)


_HEADERS: dict[int, HeaderState] = {}
_MAX_HEADERS = 4096  # bounded: an ID fuzzer must not grow it without limit


def header_key(arbitration_id: int, dlc: int, is_extended_id: bool) -> int:
    """One int per (ID, DLC, IDE), the key of header caches."""
    return arbitration_id << 5 | dlc << 1 | is_extended_id


def data_frame_bits(arbitration_id: int, data: bytes, is_extended_id: bool = False) -> int:
    """Exact length of a data frame in bits, incl. stuff bits and the 3-bit intermission.

    The header state is cached per (ID, DLC, IDE), up to 4096 of them (then started afresh).
    """
    key = arbitration_id << 5 | len(data) << 1 | is_extended_id
    header = _HEADERS.get(key)
    if header is None:
        if len(_HEADERS) >= _MAX_HEADERS:
            _HEADERS.clear()
        header = _HEADERS[key] = header_state(arbitration_id, len(data), is_extended_id)
    return bits_after_header(header, data)


def frame_bits(frame: CanFrame) -> int:
    """Exact length of ``frame`` on the bus in bits (see ``data_frame_bits``)."""
    return data_frame_bits(frame.arbitration_id, frame.data, frame.is_extended_id)


def wire_bits(arbitration_id: int, data: bytes, is_extended_id: bool = False) -> str:
    """The frame as the bus carries it ('0' dominant, '1' recessive), stuff bits included.

    The ACK slot is dominant (some receiver acknowledged). Slow; for tests and debugging.
    """
    value, width = frame_bit_stream(arbitration_id, data, is_extended_id)
    out: list[str] = []
    run, last = 0, ''
    for bit in format(value, f'0{width}b'):
        out.append(bit)
        run, last = (run + 1, last) if bit == last else (1, bit)
        if run == 5:
            last = '1' if bit == '0' else '0'
            out.append(last)
            run = 1
    return ''.join(out) + '1' + '01' + '1' * 7 + '1' * INTERMISSION_BITS


def no_stuff_bits(dlc: int, is_extended_id: bool = False) -> int:
    """Length of a frame with ``dlc`` data bytes and no stuff bit (111 for 8 bytes, standard)."""
    overhead = OVERHEAD_BITS_EXTENDED if is_extended_id else OVERHEAD_BITS_STANDARD
    return overhead + 8 * dlc + TRAILER_BITS


def worst_case_bits(dlc: int, is_extended_id: bool = False) -> int:
    """Upper bound of Davis et al. (2007), eq. 1: g + 8n + 13 + floor((g + 8n - 1) / 4)."""
    overhead = OVERHEAD_BITS_EXTENDED if is_extended_id else OVERHEAD_BITS_STANDARD
    stuffable = overhead + 8 * dlc
    return stuffable + TRAILER_BITS + (stuffable - 1) // 4


def arbitration_key(arbitration_id: int, is_extended_id: bool) -> int:
    """The arbitration field of a data frame as an integer: lower wins arbitration.

    Bits compared, MSB first: base ID (11), RTR|SRR, IDE, extension ID (18), RTR. A standard
    data frame sends RTR=0, IDE=0 where an extended frame sends SRR=1, IDE=1, so a standard
    frame beats an extended one with the same base ID. Two standard frames with the same ID
    compare equal (both finish arbitration at IDE).
    """
    if is_extended_id:
        base, ext = arbitration_id >> 18, arbitration_id & 0x3FFFF
        return (((base << 2) | 0b11) << 19) | (ext << 1)
    return arbitration_id << 21
