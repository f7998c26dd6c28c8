from __future__ import annotations

import warnings
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from simdat_ids.errors import LogFormatError
from simdat_ids.evaluation.log_reader import LogWarning, decode_candump, read_log

GOOD = '(1.000100) can0 123#1122\n(2.5) can0 12345678#0011223344556677\n'


def test_decodes_good_lines() -> None:
    batch, errors, _ = decode_candump(GOOD)
    assert errors == {}
    assert batch.arbitration_id.tolist() == [0x123, 0x12345678]
    assert batch.time_ns.tolist() == [1_000_100_000, 2_500_000_000]
    assert batch.is_extended.tolist() == [False, True]
    assert batch.dlc.tolist() == [2, 8]
    assert bytes(batch.data[0]) == b'\x11\x22' + bytes(6)


def test_bad_lines_counted_per_reason() -> None:
    text = GOOD + 'garbage\n(3.0) can0 800#11\n(3.0) can0 123#112\n(3.0) can0 123#ZZ\n' \
        '(3.0) can0 123#001122334455667788\n'
    batch, errors, examples = decode_candump(text)
    assert len(batch) == 2
    assert errors == {'malformed_line': 1, 'id_out_of_range': 1, 'odd_hex_length': 1,
                      'bad_hex': 1, 'data_too_long': 1}
    assert examples[0][0] == 3  # line numbers name the line at fault


def test_read_log_report(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / 'x.log'
    path.write_text(GOOD + 'oops\n')
    batch, report = read_log(path)
    assert report.frames == 2 and report.rejected == (('malformed_line', 1),)
    assert 'line 3' in report.summary() and len(report.sha256) == 64


def test_python_can_formats(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import can

    msgs = [can.Message(timestamp=1.0 + i * 0.01, arbitration_id=0x100 + i, data=bytes([i] * 8),
                        is_extended_id=False) for i in range(5)]
    for suffix in ('.asc', '.blf', '.csv'):
        path = tmp_path / f'x{suffix}'
        with can.Logger(str(path)) as logger:
            for m in msgs:
                logger.on_message_received(m)
        batch, report = read_log(path)
        assert batch.arbitration_id.tolist() == [0x100 + i for i in range(5)], suffix
        assert report.rejected == ()


TWO_BUSES = ('(1.000) can0 123#11\n(1.001) can2 123#11\n(1.010) can0 124#22\n'
             '(1.020) can2 7FF#33\n')


def test_a_log_of_two_buses_warns_and_reads_one_with_channel(tmp_path: Path) -> None:
    path = tmp_path / 'two.log'
    path.write_text(TWO_BUSES)
    with pytest.warns(LogWarning, match=r'two.log: 2 interfaces \(frames per interface: '
                                        r'can0 2, can2 2\) read as one bus; choose one with '
                                        r'--channel'):
        batch, report = read_log(path)
    assert len(batch) == 4 and report.channel is None
    with warnings.catch_warnings():
        warnings.simplefilter('error')   # a chosen interface is one bus: no warning
        batch, report = read_log(path, 'can2')
    assert batch.arbitration_id.tolist() == [0x123, 0x7FF]
    assert report.interfaces == (('can0', 2), ('can2', 2)) and report.channel == 'can2'
    assert report.first_time_ns == 1_000_000_000   # the capture's start, whatever is read
    assert 'two.log: 4 lines, 2 frames on can2, rejected: none' in report.summary()
    with pytest.raises(LogFormatError, match=r"no frames on interface 'vcan0' \(frames per "
                                             r'interface: can0 2, can2 2\)'):
        read_log(path, 'vcan0')


@pytest.mark.parametrize('suffix', ['.asc', '.blf'])
def test_python_can_channels(tmp_path: Path, suffix: str) -> None:
    import can

    path = tmp_path / f'two{suffix}'
    with can.Logger(str(path)) as logger:
        for i in range(6):
            logger.on_message_received(can.Message(
                timestamp=1.0 + i * 0.01, arbitration_id=0x200 + i, data=bytes(8),
                is_extended_id=False, channel=i % 2))
    with pytest.warns(LogWarning, match=r'2 interfaces \(frames per interface: 0 3, 1 3\)'):
        every, whole = read_log(path)
    batch, report = read_log(path, '1')
    assert batch.arbitration_id.tolist() == [0x201, 0x203, 0x205]
    # The capture starts at its first message, whichever interface is read.
    assert report.first_time_ns == whole.first_time_ns == int(every.time_ns[0])
    assert int(batch.time_ns[0]) - report.first_time_ns == 10_000_000


line = st.one_of(
    st.text(max_size=60),
    st.builds(
        lambda s, u, i, d: f'({s}.{u}) can0 {i}#{d}',
        st.integers(0, 10**10), st.integers(0, 999999),
        st.text('0123456789ABCDEFabcdefXR', min_size=0, max_size=9),
        st.text('0123456789ABCDEFabcdefG ', max_size=20),
    ),
)


@settings(max_examples=300, deadline=None)
@given(st.lists(line, max_size=20))
def test_fuzz_line_decoder_never_crashes_and_accounts_for_every_line(lines: list[str]) -> None:
    text = '\n'.join(line_.replace('\n', ' ').replace('\r', ' ') for line_ in lines)
    batch, errors, _ = decode_candump(text)
    nonblank = sum(1 for line_ in text.split('\n') if line_.strip())
    assert len(batch) + sum(errors.values()) == nonblank
    assert (batch.dlc <= 8).all()
    assert ((batch.arbitration_id <= 0x7FF) | batch.is_extended).all()


def test_cli_says_a_warning_in_one_line(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    from simdat_ids.cli import main

    path = tmp_path / 'two.log'
    path.write_text(''.join(f'({1 + k * 0.01:.6f}) can{2 * (k % 2)} 123#11\n' for k in range(12)))
    profile = Path(__file__).resolve().parents[1] / 'simdat_ids' / 'config' / 'road_profile.yaml'
    assert main(['eval', str(path), '--profile', str(profile), '--train-until', '0.05',
                 '--channel', 'can0']) == 0
    assert 'warning' not in capsys.readouterr().err
    assert main(['eval', str(path), '--profile', str(profile), '--train-until', '0.05']) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == ['warning: two.log: 2 interfaces (frames per interface: can0 6, can2 6) read '
                   'as one bus; choose one with --channel']
