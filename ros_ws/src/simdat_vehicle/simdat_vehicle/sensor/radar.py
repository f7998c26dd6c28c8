"""77 GHz automotive radar: detections from ground truth, rain attenuation, Markov clutter.

Signal: radar equation in dB,
    SNR(R) = Pt + Gt + Gr + 20 log(lambda) + sigma - 30 log(4 pi) - 40 log(R)
             - 10 log(k T0 B) - F - L + G_proc - A_rain(R),
and clutter enters as interference: SINR = SNR - 10 log(1 + 10^(CNR / 10)).
Detection: Swerling I target, square-law detector, one look: Pd = Pfa^(1 / (1 + SINR)), with
the false-alarm probability setting the threshold (Skolnik, Introduction to Radar Systems,
3rd ed., 2001, sec. 2.8).
Rain: specific attenuation gamma = k R^alpha [dB/km] (ITU-R P.838-3, 03/2005), two-way over
the target range. k and alpha at 77 GHz are computed from the Recommendation's own
frequency fits (its eqs. 2 and 3 with the coefficients of its Tables 1 to 4) rather than
interpolated between the 70 and 80 GHz rows of its tabulation; at 77 GHz, horizontal
polarisation, this gives k = 1.132, alpha = 0.718 (1.031 / 0.734 at 70 GHz and
1.170 / 0.711 at 80 GHz, the tabulated neighbours).
Rain also raises the clutter floor (volume backscatter), so detection range falls with rain.
Clutter: the clutter-to-noise ratio is mean(rain) + x_k with x_k a Gauss-Markov (AR(1))
process of correlation time clutter_correlation_time_s; spurious clutter detections come
from a two-state Markov chain (on/off), a ghost persisting while on. Neither is white noise.

RNG discipline: every tick draws the same number of variates for a given number of truth
targets (1 normal + 4 uniforms + 4 per target), whatever the rain, so a change of weather
changes only what the weather explains.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from simdat_vehicle.ecu_states import RadarTarget
from simdat_vehicle.protocol.world import WorldState

SPEED_OF_LIGHT_MPS = 299_792_458.0
_KT0_DBW_PER_HZ = -203.98  # 10 log10(k * 290 K)
_LN10 = math.log(10.0)
_NEWTON_ITERATIONS = 8

# ITU-R P.838-3 Tables 1..4: (a_j, b_j, c_j) rows, then m and c.
_P838_KH = ((-5.33980, -0.35351, -0.23789, -0.94158), (-0.10008, 1.26970, 0.86036, 0.64552),
            (1.13098, 0.45400, 0.15354, 0.16817), -0.18961, 0.71147)
_P838_KV = ((-3.80595, -3.44965, -0.39902, 0.50167), (0.56934, -0.22911, 0.73042, 1.07319),
            (0.81061, 0.51059, 0.11899, 0.27195), -0.16398, 0.63297)
_P838_AH = ((-0.14318, 0.29591, 0.32177, -5.37610, 16.1721),
            (1.82442, 0.77564, 0.63773, -0.96230, -3.29980),
            (-0.55187, 0.19822, 0.13164, 1.47828, 3.43990), 0.67849, -1.95537)
_P838_AV = ((-0.07771, 0.56727, -0.20238, -48.2991, 48.5833),
            (2.33840, 0.95545, 1.14520, 0.791669, 0.791459),
            (-0.76284, 0.54039, 0.26809, 0.116226, 0.116479), -0.053739, 0.83433)


def _p838_fit(table: tuple, log_f: float) -> float:
    a, b, c, m, offset = table
    gaussians = sum(aj * math.exp(-((log_f - bj) / cj) ** 2)
                    for aj, bj, cj in zip(a, b, c, strict=True))
    return gaussians + (m * log_f + offset)


@functools.lru_cache(maxsize=64)
def p838_coefficients(frequency_hz: float, tilt_rad: float = 0.0,
                      elevation_rad: float = 0.0) -> tuple[float, float]:
    """(k, alpha) of ITU-R P.838-3 eqs. 2..5; tilt 0 = horizontal, pi/2 = vertical.

    A pure function of its arguments, cached: the radar asks for the same carrier every tick.
    """
    log_f = math.log10(frequency_hz / 1e9)
    k_h = 10.0 ** _p838_fit(_P838_KH, log_f)
    k_v = 10.0 ** _p838_fit(_P838_KV, log_f)
    a_h = _p838_fit(_P838_AH, log_f)
    a_v = _p838_fit(_P838_AV, log_f)
    c2 = math.cos(elevation_rad) ** 2 * math.cos(2.0 * tilt_rad)
    k = (k_h + k_v + (k_h - k_v) * c2) / 2.0
    alpha = (k_h * a_h + k_v * a_v + (k_h * a_h - k_v * a_v) * c2) / (2.0 * k)
    return k, alpha


@dataclass(frozen=True, slots=True)
class RadarParams:
    """77 GHz radar parameters (radar equation, clutter, tracker); SI units, sources next to the
    fields."""
    frequency_hz: float = 76.5e9
    tx_power_dbm: float = 10.0
    tx_gain_dbi: float = 25.0
    rx_gain_dbi: float = 25.0
    noise_figure_db: float = 15.0
    noise_bandwidth_hz: float = 1.0e6
    system_loss_db: float = 3.0
    processing_gain_db: float = 24.0
    """Coherent integration over 256 chirps (10 log10 256)."""
    false_alarm_probability: float = 1e-6
    reference_rcs_dbsm: float = 10.0
    """Passenger car, the reference target of the detection range."""
    max_range_m: float = 250.0
    """Instrumented range: nothing beyond is reported."""
    min_range_m: float = 0.5
    half_fov_rad: float = math.radians(30.0)
    range_noise_m: float = 0.15
    range_rate_noise_mps: float = 0.10
    azimuth_noise_rad: float = math.radians(0.3)
    polarisation_tilt_rad: float = 0.0
    clutter_mean_db: float = -6.0
    """Clutter-to-noise ratio in clear air [dB]."""
    rain_clutter_db_per_decade: float = 6.0
    """CNR rise per decade of rain rate (volume backscatter grows ~ R^0.6..1.6 at mm-wave)."""
    clutter_sigma_db: float = 2.0
    clutter_correlation_time_s: float = 0.5
    ghost_on_probability: float = 0.002
    """Per tick, off -> on, in clear air."""
    ghost_on_probability_per_mm_h: float = 0.0005
    ghost_off_probability: float = 0.1
    """Per tick, on -> off (mean ghost life 10 ticks)."""
    ghost_max_range_m: float = 60.0
    tick_period_s: float = 0.02

    @property
    def wavelength_m(self) -> float:
        """Carrier wavelength [m]."""
        return SPEED_OF_LIGHT_MPS / self.frequency_hz

    @property
    def clutter_ar_coefficient(self) -> float:
        """AR(1) coefficient of the clutter process for one tick."""
        return math.exp(-self.tick_period_s / self.clutter_correlation_time_s)


@dataclass(frozen=True, slots=True)
class RadarTruth:
    """Ground truth of one radar target: range [m], range rate [m/s], azimuth [rad], RCS [dBsm]."""
    range_m: float
    range_rate_mps: float
    azimuth_rad: float
    rcs_dbsm: float = 10.0


@dataclass(frozen=True, slots=True)
class RadarModelState:
    """Radar state between ticks: AR(1) clutter deviation [dB] and the ghost target, if any."""
    clutter_deviation_db: float
    """x_k of the AR(1) clutter process (deviation from the rain-dependent mean)."""
    ghost_active: bool
    ghost_range_m: float
    ghost_range_rate_mps: float
    ghost_azimuth_rad: float


def initial_state(params: RadarParams) -> RadarModelState:
    """No clutter deviation, no ghost."""
    return RadarModelState(0.0, False, 0.0, 0.0, 0.0)


def rain_specific_attenuation_db_per_km(params: RadarParams, rain_mm_h: float) -> float:
    """Rain specific attenuation [dB/km] (ITU-R P.838 k R^alpha at the carrier frequency)."""
    if rain_mm_h <= 0.0:
        return 0.0
    k, alpha = p838_coefficients(params.frequency_hz, params.polarisation_tilt_rad)
    return k * rain_mm_h ** alpha


def clutter_mean_db(params: RadarParams, rain_mm_h: float) -> float:
    """Mean rain clutter level [dB] for rain_mm_h."""
    return params.clutter_mean_db + params.rain_clutter_db_per_decade * math.log10(
        1.0 + max(rain_mm_h, 0.0))


def _snr_constant_db(params: RadarParams) -> float:
    """All range-independent terms of the radar equation except the RCS."""
    return ((params.tx_power_dbm - 30.0) + params.tx_gain_dbi + params.rx_gain_dbi
            + 20.0 * math.log10(params.wavelength_m) - 30.0 * math.log10(4.0 * math.pi)
            - _KT0_DBW_PER_HZ - 10.0 * math.log10(params.noise_bandwidth_hz)
            - params.noise_figure_db - params.system_loss_db + params.processing_gain_db)


def sinr_db(params: RadarParams, range_m: float, rcs_dbsm: float, gamma_db_per_km: float,
            clutter_db: float) -> float:
    """Signal to interference-plus-noise ratio [dB] of a target at range_m in rain and clutter."""
    snr = (_snr_constant_db(params) + rcs_dbsm - 40.0 * math.log10(range_m)
           - 2.0 * gamma_db_per_km * range_m / 1000.0)
    return snr - 10.0 * math.log10(1.0 + 10.0 ** (clutter_db / 10.0))


def detection_probability(params: RadarParams, sinr: float) -> float:
    """Swerling I, single look: Pd = Pfa^(1 / (1 + SNR))."""
    return params.false_alarm_probability ** (1.0 / (1.0 + 10.0 ** (sinr / 10.0)))


def required_sinr_db(params: RadarParams, pd: float = 0.5) -> float:
    """SINR [dB] needed for detection probability pd at the configured false-alarm rate (Swerling
    0, approximate)."""
    return 10.0 * math.log10(math.log(params.false_alarm_probability) / math.log(pd) - 1.0)


def detection_range_m(params: RadarParams, rain_mm_h: float, clutter_db: float) -> float:
    """Range at which the reference target reaches Pd = 0.5.

    Solves g(R) = A - 40 log10 R - b R = 0 (b: two-way rain loss per metre) by Newton's
    method from the rain-free root, where g is convex and decreasing: the first step lands
    left of the root and the rest climb to it monotonically.
    """
    gamma = rain_specific_attenuation_db_per_km(params, rain_mm_h)
    slack = (_snr_constant_db(params) + params.reference_rcs_dbsm - required_sinr_db(params)
             - 10.0 * math.log10(1.0 + 10.0 ** (clutter_db / 10.0)))
    b = 2.0 * gamma / 1000.0
    r = 10.0 ** (slack / 40.0)
    if b > 0.0:
        for _ in range(_NEWTON_ITERATIONS):
            g = slack - 40.0 * math.log10(r) - b * r
            r = max(r + g / (40.0 / (r * _LN10) + b), 1e-3)
    return r


def step(
    params: RadarParams,
    state: RadarModelState,
    truth_targets: tuple[RadarTruth, ...],
    rain_mm_h: float,
    rng: np.random.Generator,
) -> tuple[RadarModelState, tuple[RadarTarget, ...], float, float]:
    """One tick: (state, detections, detection range [m], clutter-to-noise ratio [dB])."""
    phi = params.clutter_ar_coefficient
    # Python floats of the same draws: numpy scalars make every later operation slower.
    shock = float(rng.standard_normal())
    uniforms: list[float] = rng.random(4).tolist()
    u_chain, u_range, u_rate, u_az = uniforms
    deviation = phi * state.clutter_deviation_db + math.sqrt(1.0 - phi * phi) * (
        params.clutter_sigma_db * shock)
    clutter = clutter_mean_db(params, rain_mm_h) + deviation
    gamma = rain_specific_attenuation_db_per_km(params, rain_mm_h)

    detections: list[RadarTarget] = []
    noise: list[list[float]] = rng.standard_normal((len(truth_targets), 3)).tolist()
    draws: list[float] = rng.random(len(truth_targets)).tolist()
    # sinr_db's and detection_probability's terms that do not depend on the target, once per
    # tick (the same expressions: the same floats).
    snr_constant = _snr_constant_db(params)
    interference = 10.0 * math.log10(1.0 + 10.0 ** (clutter / 10.0))
    pfa = params.false_alarm_probability
    for index, target in enumerate(truth_targets):
        if not (params.min_range_m <= target.range_m <= params.max_range_m
                and abs(target.azimuth_rad) <= params.half_fov_rad):
            continue
        range_m = target.range_m
        sinr = (snr_constant + target.rcs_dbsm - 40.0 * math.log10(range_m)
                - 2.0 * gamma * range_m / 1000.0) - interference
        if draws[index] < pfa ** (1.0 / (1.0 + 10.0 ** (sinr / 10.0))):
            detections.append(RadarTarget(
                range_m=target.range_m + params.range_noise_m * noise[index][0],
                range_rate_mps=target.range_rate_mps
                + params.range_rate_noise_mps * noise[index][1],
                azimuth_rad=target.azimuth_rad + params.azimuth_noise_rad * noise[index][2],
                snr_db=sinr))

    # Spurious clutter detection: a two-state Markov chain; a ghost keeps its place while on.
    ghost = state
    if state.ghost_active:
        if u_chain < params.ghost_off_probability:
            ghost = RadarModelState(deviation, False, 0.0, 0.0, 0.0)
    else:
        p_on = params.ghost_on_probability + params.ghost_on_probability_per_mm_h * max(
            rain_mm_h, 0.0)
        if u_chain < p_on:
            ghost = RadarModelState(
                deviation, True, params.min_range_m + u_range * (
                    params.ghost_max_range_m - params.min_range_m),
                (u_rate - 0.5) * 2.0,
                (u_az - 0.5) * 2.0 * params.half_fov_rad)
    new_state = RadarModelState(deviation, ghost.ghost_active, ghost.ghost_range_m,
                                ghost.ghost_range_rate_mps, ghost.ghost_azimuth_rad)
    if new_state.ghost_active:
        detections.append(RadarTarget(new_state.ghost_range_m, new_state.ghost_range_rate_mps,
                                      new_state.ghost_azimuth_rad, clutter))
    detections.sort(key=lambda d: d.range_m)
    return new_state, tuple(detections), detection_range_m(params, rain_mm_h, clutter), clutter


def truth_from_world(world: WorldState, rcs_dbsm: float = 10.0) -> tuple[RadarTruth, ...]:
    """Targets ahead of the ego (actors[0]), bumper to bumper, for a forward-looking radar."""
    if not world.actors:
        return ()
    ego = world.actors[0]
    targets = []
    for actor in world.actors[1:]:
        dx = actor.x_m - ego.x_m - 0.5 * (ego.length_m + actor.length_m)
        dy = actor.y_m - ego.y_m
        if dx <= 0.0:
            continue
        azimuth = math.atan2(dy, dx)
        rate = (actor.speed_mps * math.cos(actor.heading_rad - ego.heading_rad)
                - ego.speed_mps) * math.cos(azimuth)
        targets.append(RadarTruth(math.hypot(dx, dy), rate, azimuth, rcs_dbsm))
    return tuple(targets)
