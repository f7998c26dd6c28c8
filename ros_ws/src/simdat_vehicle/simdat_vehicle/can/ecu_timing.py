"""ECU timing model: each ECU's oscillator and its transmit task (issue 13, DESIGN.md CAN).

An ECU keeps time with its own crystal: local time runs at (1 + drift_ppm 1e-6) of simulated
(global) time and starts at a boot offset after global 0 (the start-up phase). A cyclic message
is due at local time start_delay + n x cycle_time; the transmit task that sends it is released
late by a jitter ``scale x cycle_time x X`` with X ~ Beta(shape, shape) on [0, 1] (a bounded
release jitter, as OSEK/AUTOSAR response-time analysis models it), occasionally overruns (an
extra delay of up to ``overrun_max_fraction`` of the period) or skips the cycle. ``scale`` is
drawn once per message from a log-normal, so messages of one ECU differ as they do on a real
bus. Parameters come from ``config/ecu_timing.yaml`` (fitted on the benign starts of the ROAD
captures by ``simdat experiment ecu-timing-fit``; the literature ranges they must lie in are in
that file with their sources).

Randomness: one SeedSequence child per ECU (``component_seed_sequence(seed, 'ecu_timing.'
+ ECU)``) draws the clock; each message draws its scale and per-instance jitter from its own
child of that sequence (keyed by the message name), so the draws of one message never depend
on how instances fall into ticks or on the other messages. Times are integer nanoseconds.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from simdat_vehicle.errors import ParameterError
from simdat_vehicle.protocol.step import component_seed_sequence

DEFAULT_TIMING_PATH = Path(__file__).resolve().parents[1] / 'config' / 'ecu_timing.yaml'
PPM = 1e-6
NS_PER_MS = 1_000_000
UNIFORM_BLOCK = 512
"""Uniforms drawn from a message's stream at a time (about 70 releases' worth)."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra='forbid', frozen=True)


class OscillatorParams(_Strict):
    """The ECU's clock: drift ~ N(0, drift_ppm_sd) clipped to +-drift_ppm_limit [ppm];
    boot offset ~ U(0, boot_offset_max_ms) [ms] (start-up phase before local time 0)."""

    drift_ppm_sd: float = Field(ge=0.0, le=1000.0)
    drift_ppm_limit: float = Field(ge=0.0, le=1000.0)
    boot_offset_max_ms: float = Field(ge=0.0, le=1000.0)


class PeriodClassParams(_Strict):
    """Transmit-task timing of the messages whose cycle time is at most ``max_period_ms``."""

    max_period_ms: float = Field(gt=0.0)
    scale_log_mean: float = Field(ge=-20.0, le=0.0)
    """Mean of ln(scale); scale = the release-jitter bound as a fraction of the period."""
    scale_log_sd: float = Field(ge=0.0, le=5.0)
    shape: float = Field(gt=0.0, le=50.0)
    """Beta(shape, shape) of the release jitter on [0, scale x period] (1 = uniform)."""
    skip_probability: float = Field(ge=0.0, le=0.5)
    overrun_probability: float = Field(ge=0.0, le=0.5)
    overrun_max_fraction: float = Field(default=0.5, ge=0.0, lt=1.0)
    """An overrun delays the release by U(0, this) x period on top of the jitter."""


class EcuTimingParams(_Strict):
    """Every ECU's timing parameters (one file for the vehicle; ideal when not enabled)."""

    enabled: bool = True
    oscillator: OscillatorParams
    max_scale: float = Field(default=0.45, gt=0.0, lt=1.0)
    """Upper clip of a message's jitter scale [fraction of the period]: releases stay in order."""
    event_jitter_ms: float = Field(default=1.0, ge=0.0, le=100.0)
    """Bound of the release jitter of an event-triggered transmission [ms]."""
    period_classes: tuple[PeriodClassParams, ...] = Field(min_length=1)
    fitted_on: dict[str, object] = Field(default_factory=dict)

    @model_validator(mode='after')
    def _sorted_classes(self) -> EcuTimingParams:
        bounds = [c.max_period_ms for c in self.period_classes]
        if bounds != sorted(bounds) or len(set(bounds)) != len(bounds):
            raise ValueError('period_classes: max_period_ms must increase strictly')
        return self

    @classmethod
    def ideal(cls) -> EcuTimingParams:
        """No clock error, no jitter: every message exactly on its DBC schedule."""
        return cls(enabled=False,
                   oscillator=OscillatorParams(drift_ppm_sd=0.0, drift_ppm_limit=0.0,
                                               boot_offset_max_ms=0.0),
                   period_classes=(PeriodClassParams(
                       max_period_ms=1e9, scale_log_mean=-20.0, scale_log_sd=0.0, shape=1.0,
                       skip_probability=0.0, overrun_probability=0.0),))

    def period_class(self, cycle_time_ns: int) -> PeriodClassParams:
        """The class of a cycle time (the last class takes everything longer)."""
        for item in self.period_classes:
            if cycle_time_ns <= item.max_period_ms * NS_PER_MS:
                return item
        return self.period_classes[-1]


def load_ecu_timing(path: Path | None = None) -> EcuTimingParams:
    """Read and validate an ECU timing file (the packaged one by default)."""
    path = path or DEFAULT_TIMING_PATH
    try:
        raw = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError) as err:
        raise ParameterError(f'{path}: cannot read ECU timing parameters: {err}') from err
    if not isinstance(raw, dict) or 'ecu_timing' not in raw:
        raise ParameterError(f'{path}: ecu_timing: missing top-level key')
    try:
        return EcuTimingParams.model_validate(raw['ecu_timing'])
    except ValidationError as err:
        first = err.errors()[0]
        where = '.'.join(str(p) for p in first['loc'])
        raise ParameterError(f'{path}: ecu_timing.{where}: {first["msg"]}') from err


@lru_cache(maxsize=4)
def default_ecu_timing() -> EcuTimingParams:
    """The packaged parameters, read once per process."""
    return load_ecu_timing()


def _johnk_log(u: float, v: float, shape: float) -> float:
    """Johnk's beta(shape, shape) in log space, numpy's branch for X + Y underflowing to 0."""
    log_x = math.log(u) / shape
    log_y = math.log(v) / shape
    log_max = log_x if log_x > log_y else log_y
    log_x -= log_max
    log_y -= log_max
    return math.exp(log_x - math.log(math.exp(log_x) + math.exp(log_y)))


def _child(parent: np.random.SeedSequence, name: str) -> np.random.SeedSequence:
    key = int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], 'little')
    return np.random.SeedSequence(entropy=parent.entropy,
                                  spawn_key=tuple(parent.spawn_key) + (key,))


def _rng(sequence: np.random.SeedSequence) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(sequence))


@dataclass(frozen=True, slots=True)
class EcuClock:
    """local = (global - boot_offset_ns) x (1 + drift_ppm 1e-6), all in ns."""

    boot_offset_ns: int
    drift_ppm: float

    def to_global_ns(self, local_ns: float) -> int:
        """The simulated (bus) time of an instant of the ECU's local clock [ns]."""
        return self.boot_offset_ns + int(round(local_ns / (1.0 + self.drift_ppm * PPM)))

    def to_local_ns(self, global_ns: int) -> float:
        """The ECU's local clock reading at a simulated instant [ns]."""
        return (global_ns - self.boot_offset_ns) * (1.0 + self.drift_ppm * PPM)


class EcuTiming:
    """The clock of one ECU and the jitter streams of its messages, for one run."""

    def __init__(self, params: EcuTimingParams, ecu: str, seed: int) -> None:
        self.params = params
        self._sequence = component_seed_sequence(seed, f'ecu_timing.{ecu}')
        if not params.enabled:
            self.clock = EcuClock(0, 0.0)
            return
        rng = _rng(self._sequence)
        osc = params.oscillator
        drift = float(np.clip(rng.normal(0.0, osc.drift_ppm_sd) if osc.drift_ppm_sd else 0.0,
                              -osc.drift_ppm_limit, osc.drift_ppm_limit))
        boot = int(round(rng.uniform(0.0, osc.boot_offset_max_ms) * NS_PER_MS))
        self.clock = EcuClock(boot, drift)

    def cyclic(self, name: str, cycle_time_ns: int, start_delay_ns: int) -> CyclicSchedule:
        """The release schedule of one cyclic message of this ECU."""
        return CyclicSchedule(self, name, cycle_time_ns, start_delay_ns)

    def event_rng(self, name: str) -> np.random.Generator:
        """The stream of the event-triggered releases of one message."""
        return _rng(_child(self._sequence, f'{name}.event'))


class CyclicSchedule:
    """Release instants [global ns] of one cyclic message, generated in order, on demand."""

    def __init__(self, timing: EcuTiming, name: str, cycle_time_ns: int,
                 start_delay_ns: int) -> None:
        self.cycle_time_ns = cycle_time_ns
        self.start_delay_ns = start_delay_ns
        self._clock = timing.clock
        params = timing.params
        self._enabled = params.enabled
        self._params = params.period_class(cycle_time_ns)
        self._overrun_max = self._params.overrun_max_fraction
        self._rng = _rng(_child(timing._sequence, name))
        if self._enabled:
            c = self._params
            raw = float(np.exp(self._rng.normal(c.scale_log_mean, c.scale_log_sd)))
            self.scale = min(raw, params.max_scale)
        else:
            self.scale = 0.0
        # Per-instance constants of _draw, read once (it runs for every frame of the run).
        self._jitter_bound_ns = self.scale * cycle_time_ns
        self._shape = self._params.shape
        self._overrun_probability = self._params.overrun_probability
        self._skip_probability = self._params.skip_probability
        self._boot_ns = self._clock.boot_offset_ns
        self._rate = 1.0 + self._clock.drift_ppm * PPM
        self._johnk = self._shape <= 1.0
        self._inverse_shape = 1.0 / self._shape
        self._block: list[float] = []   # uniforms drawn from the stream, not used yet
        self._pos = 0
        self._n = 0
        self._last_ns = -1
        self._next: int | None = None  # next release, None if that instance is skipped
        self.due_ns = 0
        """The instant [global ns] of the next instance (a skipped one too): releases_before
        returns nothing for an end at or before it."""
        self._draw()

    def _refill(self, pos: int) -> list[float]:
        """The uniforms not used yet, then the next UNIFORM_BLOCK of the message's stream."""
        self._block = self._block[pos:] + self._rng.random(UNIFORM_BLOCK).tolist()
        self._pos = 0
        return self._block

    def _draw(self) -> None:
        """Draw instance ``self._n`` (jitter, overrun, skip): 3 uniforms, then the beta.

        The arithmetic is EcuClock.to_global_ns's and the order of the draws is fixed, so the
        instants are the same for any tick length. With shape <= 1 numpy's Generator.beta is
        Johnk's algorithm on the stream's uniforms (numpy/random/src/distributions/
        distributions.c, random_beta); it is run here, the same operations, on uniforms
        taken from the stream in blocks: the same numbers as 3 ``random()`` and one
        ``beta(shape, shape)`` per instance (test_ecu_timing checks it), without two numpy
        calls per frame. Nothing else draws from a message's stream after its scale.
        """
        n, period = self._n, self.cycle_time_ns
        local = float(self.start_delay_ns + n * period)
        skip = False
        if self._enabled:
            if self._johnk:
                block, pos = self._block, self._pos
                if pos + 3 > len(block):
                    block, pos = self._refill(pos), 0
                u_skip, u_over, u_frac = block[pos], block[pos + 1], block[pos + 2]
                pos += 3
                inverse = self._inverse_shape
                while True:
                    if pos + 2 > len(block):
                        block, pos = self._refill(pos), 0
                    u, v = block[pos], block[pos + 1]
                    pos += 2
                    x_part, y_part = u ** inverse, v ** inverse
                    total = x_part + y_part
                    if total <= 1.0 and u + v > 0.0:
                        break
                self._pos = pos
                x = x_part / total if total > 0 else _johnk_log(u, v, self._shape)
            else:
                rng = self._rng
                u_skip, u_over, u_frac = rng.random(3).tolist()
                x = rng.beta(self._shape, self._shape)
            local += self._jitter_bound_ns * x
            if u_over < self._overrun_probability:
                local += u_frac * self._overrun_max * period
            skip = n > 0 and u_skip < self._skip_probability
        release = self._boot_ns + int(round(local / self._rate))
        if release <= self._last_ns:
            release = self._last_ns + 1
        self._next = None if skip else release
        self.due_ns = release

    def releases_before(self, end_ns: int) -> list[int]:
        """Every release instant < end_ns not returned yet, in order (skipped ones left out)."""
        out = []
        while self.due_ns < end_ns:
            if self._next is not None:
                out.append(self._next)
                self._last_ns = self._next
            self._n += 1
            self._draw()
        return out


_HEADER = """\
# ECU timing model (simdat_vehicle/can/ecu_timing.py): every ECU's oscillator and transmit task.
# WRITTEN BY `simdat experiment ecu-timing-fit` (fitted on the benign starts of the ROAD
# captures, i.e. the frames before each capture's injection interval in metadata.json); do not
# edit the fitted numbers by hand, re-run the command. Separate from vehicle.yaml on purpose.
#
# Literature ranges the fitted values must lie in:
# - Crystal oscillators: tolerance of tens of ppm (typ. +-10 ... +-100 ppm over temperature and
#   ageing); Cho & Shin, "Fingerprinting Electronic Control Units for Vehicle Intrusion
#   Detection", USENIX Security 2016, measure per-ECU clock skews of that order on real cars.
#   ISO 11898-1 bit timing tolerates far more (up to 1.58 % oscillator tolerance), so the bus
#   itself does not bound it.
# - Transmit task: release jitter J_m bounded within the period, as in CAN response-time
#   analysis (Tindell & Burns 1994; Davis, Burns, Bril & Lukkien, Real-Time Systems 35(3),
#   2007); OSEK/AUTOSAR cyclic tasks on a 1 ms OS tick jitter by up to their preemption and
#   queueing delay, a fraction of the period (here: scale <= max_scale).
# - Start-up phase: an ECU starts transmitting some time after power-up (GenMsgStartDelayTime
#   per message in the DBC, plus the ECU's boot offset here; not observable in ROAD, whose
#   captures start mid-drive, so boot_offset_max_ms is a stated assumption, not fitted).
"""


def dump_ecu_timing(params: EcuTimingParams) -> str:
    """The YAML text of ``params`` with the header that states the sources."""
    doc = {'ecu_timing': params.model_dump(mode='json')}
    return _HEADER + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=99)
