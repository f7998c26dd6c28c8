"""Exact classic CAN frame lengths: CRC-15, actual stuff bits, the Davis et al. bounds."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from simdat_supervisor.can.bits import (
    arbitration_key,
    bits_after_header,
    crc15,
    data_frame_bits,
    frame_bit_stream,
    frame_bits,
    header_key,
    header_state,
    no_stuff_bits,
    stuff_bit_count,
    wire_bits,
    worst_case_bits,
)
from simdat_vehicle.can.frame import CanFrame

TRAILER = '1' + '01' + '1' * 7 + '111'  # CRC delimiter, ACK slot + delimiter, EOF, intermission


def _reference_crc15(bits: str) -> int:
    crc = 0
    for bit in bits:
        feedback = int(bit) ^ (crc >> 14)
        crc = (crc << 1) & 0x7FFF
        if feedback:
            crc ^= 0x4599
    return crc


def test_crc15_check_value() -> None:
    # reveng catalogue, CRC-15/CAN: check = 0x059E over b'123456789'
    assert crc15(int.from_bytes(b'123456789', 'big'), 72) == 0x059E
    assert _reference_crc15(format(int.from_bytes(b'123456789', 'big'), '072b')) == 0x059E


def test_all_dominant_frame_by_hand() -> None:
    # ID 0, DLC 0: SOF..DLC are 19 zeros and the CRC of zeros is zero, so 34 zeros in a row:
    # a stuff '1' after every 5 zeros (6 of them), 34 + 6 + 13 = 53 bits.
    assert frame_bit_stream(0, b'') == (0, 34)
    assert wire_bits(0, b'') == ('00000' + '1') * 6 + '0000' + TRAILER
    assert data_frame_bits(0, b'') == 53


def test_stuff_bit_counts_towards_next_run() -> None:
    # 00000 (stuff 1) 1111 -> the stuff bit and four 1s make five: second stuff bit.
    assert stuff_bit_count(0b000001111, 9) == 2
    assert stuff_bit_count(0b00000111, 8) == 1
    assert stuff_bit_count(0b0101010101, 10) == 0


def test_header_fields_in_stream() -> None:
    value, width = frame_bit_stream(0x123, b'\xAB', False)
    bits = format(value, f'0{width}b')
    assert width == 34 + 8
    assert bits[0] == '0'                               # SOF
    assert bits[1:12] == format(0x123, '011b')          # identifier
    assert bits[12:15] == '000'                         # RTR, IDE, r0
    assert bits[15:19] == '0001'                        # DLC
    assert bits[19:27] == format(0xAB, '08b')           # data
    assert int(bits[27:], 2) == _reference_crc15(bits[:27])
    value, width = frame_bit_stream(0x1ABCDE12, b'', True)
    bits = format(value, f'0{width}b')
    assert width == 54
    assert bits[1:12] == format(0x1ABCDE12 >> 18, '011b')  # base ID
    assert bits[12:14] == '11'                              # SRR, IDE
    assert bits[14:32] == format(0x1ABCDE12 & 0x3FFFF, '018b')
    assert bits[32:39] == '0000000'                         # RTR, r1, r0, DLC


def test_formula_bounds_of_davis_et_al() -> None:
    # Linux can_frame_bits / Davis et al. (2007), 3-bit intermission included.
    assert (no_stuff_bits(8), worst_case_bits(8)) == (111, 135)
    assert (no_stuff_bits(8, True), worst_case_bits(8, True)) == (131, 160)
    assert (no_stuff_bits(0), worst_case_bits(0)) == (47, 55)


def test_frame_without_stuff_bits_has_minimum_length() -> None:
    # Alternating bits in ID and data; pick the last byte so that the CRC has no run of 5.
    last = next(x for x in range(256)
                if data_frame_bits(0x555, b'\x55' * 7 + bytes((x,))) == 111)
    assert '00000' not in wire_bits(0x555, b'\x55' * 7 + bytes((last,)))[:98]


def test_worst_case_pattern_frame() -> None:
    # ID 0: 15 zeros before DLC -> 3 stuff bits; then DLC 1000 and data 0x3C... make the
    # stream 000+00 | 1111 | 0000 | ... so that every 4 data bits force a stuff bit (16).
    # 98 + 19 stuff + 13 = 130. The bound 135 is not reachable by any 8-byte standard frame:
    # RTR=IDE=r0=0 followed by DLC=1000 breaks the 5-4-4-... run pattern it assumes, and the
    # CRC is not free. A brute-force search of IDs and last bytes tops out at 132.
    data = bytes.fromhex('3c' * 8)
    assert data_frame_bits(0, data) == 130
    wire = wire_bits(0, data)
    assert len(wire) == 130 and '000000' not in wire and '111111' not in wire[:-12]
    assert data_frame_bits(0x7FE, data[:7] + b'\x07') == 132 <= worst_case_bits(8)


@settings(deadline=None)  # no timing in tests: a loaded machine is slow
@given(st.booleans(), st.integers(0, 0x1FFFFFFF), st.binary(max_size=8))
def test_length_within_bounds_and_matches_wire(extended: bool, raw_id: int,
                                               data: bytes) -> None:
    can_id = raw_id if extended else raw_id & 0x7FF
    bits = data_frame_bits(can_id, data, extended)
    assert no_stuff_bits(len(data), extended) <= bits <= worst_case_bits(len(data), extended)
    assert bits == len(wire_bits(can_id, data, extended))
    assert bits == frame_bits(CanFrame(can_id, data, extended))
    value, width = frame_bit_stream(can_id, data, extended)
    assert value & 0x7FFF == _reference_crc15(format(value >> 15, f'0{width - 15}b'))


def test_arbitration_key_order() -> None:
    assert arbitration_key(0x100, False) < arbitration_key(0x100 << 18, True)
    assert arbitration_key(0x100 << 18 | 0x3FFFF, True) < arbitration_key(0x101, False)
    assert arbitration_key(0x0FF << 18 | 0x3FFFF, True) < arbitration_key(0x100, False)
    assert arbitration_key(5, True) < arbitration_key(6, True)
    assert arbitration_key(0x7FF, False) == 0x7FF << 21  # the forensic bus inlines this


@settings(deadline=None)  # no timing in tests: a loaded machine is slow
@given(st.booleans(), st.integers(0, 0x1FFFFFFF),
       st.lists(st.sampled_from((0x00, 0xFF, 0x3C, 0xC3, 0x0F, 0xF0, 0x55)), max_size=8))
def test_table_length_equals_bit_by_bit_stuffing(extended: bool, raw_id: int,
                                                 data: list[int]) -> None:
    # Runs of equal bits across bytes: the per-byte tables (CRC by position, stuffing with
    # the count in the state) against the plain one-bit-at-a-time stuffing automaton.
    can_id = raw_id if extended else raw_id & 0x7FF
    value, width = frame_bit_stream(can_id, bytes(data), extended)
    expected = width + stuff_bit_count(value, width) + 13
    assert data_frame_bits(can_id, bytes(data), extended) == expected


def test_fast_length_equals_wire_on_random_frames() -> None:
    # The 16-bit-chunk length against the bit-exact encoder (wire_bits: header, CRC-15 by
    # the shift register, stuffing bit by bit) on 20 000 seeded random frames, a third of
    # them made of run-heavy bytes, every DLC, both ID kinds; through the forensic bus's
    # cached path and the plain function.
    rng = np.random.default_rng(20261215)
    runs = np.array([0x00, 0xFF, 0x0F, 0xF0, 0x1F, 0xE0, 0x83, 0x7C, 0x3C, 0xC3], np.uint8)
    header = {}
    for index in range(20_000):
        dlc = int(rng.integers(0, 9))
        extended = bool(rng.integers(0, 2))
        can_id = int(rng.integers(0, (1 << 29) if extended else (1 << 11)))
        data = (rng.choice(runs, dlc) if index % 3 == 0
                else rng.integers(0, 256, dlc, dtype=np.uint8)).tobytes()
        expected = len(wire_bits(can_id, data, extended))
        key = header_key(can_id, dlc, extended)
        state = header.setdefault(key, header_state(can_id, dlc, extended))
        assert bits_after_header(state, data) == expected, (hex(can_id), data.hex())
        assert data_frame_bits(can_id, data, extended) == expected, (hex(can_id), data.hex())
