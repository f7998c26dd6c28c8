"""A CPU wake-up latency request (Linux PM QoS) held while a lockstep run lasts.

A lockstep tick is a chain of wake-ups: the supervisor's requests wake five client processes,
their responses wake the supervisor, each through a DDS listener thread and an executor's wait.
A CPU with nothing to run goes idle; waking it from its idle state costs more than the
message. On a virtual machine the idle state is a halt that exits to the host, and on this
2-core VM that halt made the bare protocol (``bench/dds_floor.py``: 5 empty service calls per
tick) 2.0 ms per tick against 1.4 with the CPUs kept polling.

Writing a latency bound to ``/dev/cpu_dma_latency`` (Documentation/power/pm_qos_interface.rst:
a signed 32-bit value in microseconds, held as long as the file stays open) tells the cpuidle
governor to use no idle state slower to leave than that; 0 keeps idle CPUs polling. The kernel
drops the request when the file is closed, also when the process dies. Only the run's wall
time changes (an idle CPU then spins: it draws more power), never what is recorded. Writing
the file needs root (or a udev rule); without it the run goes on with the system's idle states
and one line says why.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path
from types import TracebackType

CPU_DMA_LATENCY = Path('/dev/cpu_dma_latency')
NOT_REQUESTED = -1  # the parameter's default: leave the system's idle states as they are
_UNCHANGED = "the CPUs keep the system's idle states"


class CpuWakeLatency:
    """Context manager holding a CPU wake-up latency request of ``latency_us`` [µs] (0: poll;
    ``NOT_REQUESTED``: nothing held). ``status`` says what was done, in one line."""

    def __init__(self, latency_us: int, path: Path = CPU_DMA_LATENCY) -> None:
        if latency_us < NOT_REQUESTED or latency_us > 2 ** 31 - 1:
            raise ValueError(f'cpu wake latency: {latency_us} us is not in [-1, 2^31 - 1]')
        self.latency_us = latency_us
        self.path = path
        self.status = 'cpu wake latency: not requested'
        self._fd: int | None = None

    def hold(self) -> str:
        """Make the request (nothing for ``NOT_REQUESTED``); returns ``status``."""
        if self.latency_us == NOT_REQUESTED or self._fd is not None:
            return self.status
        try:
            fd = os.open(self.path, os.O_WRONLY)
            try:
                os.write(fd, struct.pack('=i', self.latency_us))
            except OSError:
                os.close(fd)  # a request not written is none
                raise
        except OSError as err:
            self.status = f'cpu wake latency: {self.path}: {err.strerror}; {_UNCHANGED}'
            return self.status
        self._fd = fd
        self.status = (f'cpu wake latency: at most {self.latency_us} us while the run lasts '
                       f'({self.path})')
        return self.status

    @property
    def held(self) -> bool:
        """True while the request is in force."""
        return self._fd is not None

    def release(self) -> None:
        """End the request (the kernel drops it with the last open file); idempotent."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> CpuWakeLatency:
        self.hold()
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()
