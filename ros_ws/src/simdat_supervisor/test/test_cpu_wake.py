"""The CPU wake-up latency request: what it writes, that it ends, and what it says otherwise."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

from simdat_supervisor.run.cpu_wake import CPU_DMA_LATENCY, NOT_REQUESTED, CpuWakeLatency


def test_the_request_is_a_signed_32_bit_value_held_until_release(tmp_path: Path) -> None:
    # A regular file stands in for the device: the kernel reads the same 4 bytes.
    device = tmp_path / 'cpu_dma_latency'
    device.write_bytes(b'')
    wake = CpuWakeLatency(0, device)
    assert 'at most 0 us' in wake.hold() and wake.held
    assert device.read_bytes() == struct.pack('=i', 0)
    wake.hold()  # held already: no second write
    assert device.read_bytes() == struct.pack('=i', 0)
    wake.release()
    wake.release()
    assert not wake.held
    with CpuWakeLatency(75, device) as again:
        assert again.held
    assert not again.held
    assert device.read_bytes()[-4:] == struct.pack('=i', 75)


def test_without_the_device_or_the_right_the_run_goes_on_and_says_why(tmp_path: Path) -> None:
    wake = CpuWakeLatency(0, tmp_path / 'missing')
    status = wake.hold()
    assert not wake.held
    assert status.startswith(f'cpu wake latency: {tmp_path / "missing"}: No such file')
    assert status.endswith("the CPUs keep the system's idle states")
    assert '\n' not in status


def test_not_requested_touches_nothing(tmp_path: Path) -> None:
    device = tmp_path / 'cpu_dma_latency'
    with CpuWakeLatency(NOT_REQUESTED, device) as wake:
        assert not wake.held and wake.status == 'cpu wake latency: not requested'
    assert not device.exists()


@pytest.mark.parametrize('value', [-2, 2 ** 31])
def test_out_of_range_values_are_refused(value: int) -> None:
    with pytest.raises(ValueError, match='not in'):
        CpuWakeLatency(value)


@pytest.mark.skipif(not CPU_DMA_LATENCY.exists(), reason='this kernel has no PM QoS device')
def test_the_real_device_takes_the_request_when_permitted() -> None:
    wake = CpuWakeLatency(0)
    wake.hold()
    try:
        # root (CI here) holds it; anyone else gets the one-line reason
        assert wake.held or 'Permission denied' in wake.status
    finally:
        wake.release()
