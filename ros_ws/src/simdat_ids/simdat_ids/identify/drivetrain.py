"""Drivetrain identification: overall gear ratios, the number of gears, tyre scale, and the
converter lock-up or clutch-open states the log shows.

Method (issue 15 section 2):

1. At every engine-speed frame of the training part, the driven wheels' mean speed as of that
   frame (at most ``MAX_AGE_S`` old). Where the car moves (> ``MIN_SPEED_MPS``) and the
   engine turns, k = engine speed / wheel speed [rad/m]; the overall ratio (gear x final
   drive) is k x tyre radius.
2. Steady samples only: the log ratio moves by less than ``STEADY_STEP`` to both neighbours
   (a shift, a slipping clutch or converter moves it faster).
3. Lock-up released off the pedal (``_released``): a converter automatic may open its lock-up
   whenever the driver is off the accelerator or on the brake (Toyota's ECT ECU does, on the
   stop light switch and the throttle's idle contacts [TOY-ECT], rav4_2018.yaml). The wheels
   then drive the engine through the open converter, below the gear line by the overrun
   slip, and those samples form lines of their own that are no gears. So the coupled lines
   are first found on the drive samples alone (pedal on, brake off), and coast samples
   further below one than its residual allows (``OVERRUN_BAND_SD`` robust sd, at least
   ``STEADY_STEP``) and by less than ``MAX_OVERRUN_SLIP`` are left out of the fit (reported
   as ``released_samples`` and ``overrun_slip``). Coast samples are told by the brake switch
   (the first ``BRAKE_PRESSED``-like bit the log holds) or else the brake pressure above
   ``BRAKE_ON`` of its range, an accelerator-released bit (``GAS_RELEASED``-like) and the
   pedal at or below ``COAST_PEDAL`` of its range; a
   stale one (older than ``PEDAL_MAX_AGE_S``) counts as coast. Without a pedal signal the
   wheels slowing (``_decelerating``) stands in for it: on a level road the wheels drive the
   engine only while the car slows (a downhill overrun at steady speed is missed).
4. A Gaussian mixture with a uniform background on log k, the number of components chosen by
   BIC (``mixture.py``). Components closer than ``MERGE_GAP`` are merged (a line is not
   exactly Gaussian, so BIC spends several components on it); each narrow merged group
   (robust sd < ``MAX_LINE_SD``, share >= ``MIN_WEIGHT``) is a line on which engine and
   wheels turn in a fixed ratio.
5. Lines, fastest ratio first, are gears 1..G. With a pedal signal each line's share of
   closed-pedal (coast) samples is reported; a converter that is open in a gear shows as two
   lines, one above the gear ratio in drive (turbine slower than the pump) and one below it
   on the overrun (pump slower): such a pair (a drive-only line and a coast-only line less than
   ``MAX_PAIR_GAP`` apart) is one gear whose ratio lies between them; its estimate is their
   geometric mean with half the gap as its uncertainty, and the gear is reported unlocked.
   Since step 3 such a coast line is taken for a released lock-up and left out whenever the
   drive-only fit finds its drive line narrow: from speeds alone a gear open both ways at a
   steady load looks like a locked gear released on the overrun, and [TOY-ECT] says the
   latter is what a Toyota does; such a gear then reads as locked, high by its drive slip.
   Samples off every line below ``lockup speed`` are the converter's or clutch's slip states.

What the log cannot give: the tyre radius. Only engine speed per wheel speed is observable;
the ratios are written for the tyre radius the skeleton (or ``--tyre-radius``) gives, and the
IDS rule uses ratio / radius, which is what was fitted. The constants below are chosen on
physics grounds, not fitted on any log: 1 % is the accuracy goal of the ratios, so a line
must be tighter than that.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field, replace

import numpy as np

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.identify.fitted import Fitted
from simdat_ids.identify.mixture import MixtureFit, select_mixture
from simdat_ids.identify.roles import Roles
from simdat_ids.identify.series import Series, mean_at, sample_at, series

MAX_AGE_S = 0.1
"""Wheel sample at most this old at an engine frame [s] (two periods of a 50 ms message)."""
MIN_SPEED_MPS = 2.0
"""Below this the launch device slips (creep, clutch launch) [m/s]."""
STEADY_STEP = 0.01
"""Largest log-ratio step to either neighbouring sample on a steady line (1 %)."""
MAX_LINE_SD = 0.005
"""A line (a gear) is narrower than this in log ratio (robust sd; half the 1 % goal)."""
MAX_SLIP_SD = 0.03
"""A wider component is background (shifts, launches), not a gear's slip mode."""
MIN_WEIGHT = 0.01
"""A line holds at least this share of the steady samples."""
MIN_LINE_SAMPLES = 50
"""... and at least this many samples (1-2 s of engine frames)."""
MAX_COMPONENTS = 14
"""Mixture sizes tried (a 10-speed box with open-converter pairs in its low gears)."""
BIN_WIDTH = 0.002
"""Histogram bin of the mixture's start values, in log ratio (0.2 %)."""
MIN_SD = 2e-4
"""Floor of a component's sd in log ratio (sensor quantisation)."""
MERGE_GAP = 0.02
"""Mixture components closer than this in log ratio (2 %) are one line; gear steps are
wider (a 10-speed's top steps are ~10 %), an open converter's slip ~5 %."""
SLIP_EDGE = 0.05
"""Quantile taken as a slip mode's least-slip edge."""
MAX_PAIR_GAP = 0.15
"""An open-converter drive/coast pair lies at most this far apart in log ratio (15 %)."""
COAST_PEDAL = 0.01
"""Pedal at or below this fraction of its range (or 1 %) counts as released (coast)."""
MIN_SHARE = 0.1
"""A line is 'drive only' or 'coast only' when the other kind is below this share."""
BRAKE_ON = 0.01
"""Brake pressure above this fraction of its range counts as braking (the stop light switch
closes before the pressure rises; 1 % as for the pedal)."""
PEDAL_MAX_AGE_S = 1.0
"""A pedal or brake sample older than this tells nothing about a frame [s]."""
DECEL_HALF_WINDOW_S = 0.25
"""Without a pedal signal: the wheel speed slope is taken over +- this [s] (twenty 80 Hz wheel
frames; well under a coast's duration)."""
MAX_OVERRUN_SLIP = 0.15
"""A coast sample at most this far below a coupled line in log ratio (15 %, an open
converter's slip near its coupling point and beyond) is that gear with its lock-up released."""
OVERRUN_BAND_SD = 3.0
"""A coast sample within this many robust sd of a coupled line, and at least STEADY_STEP (the
1 % accuracy goal; wheel-speed quantisation alone reaches it at low speed), is on it."""


@dataclass(frozen=True)
class Line:
    """A steady ratio line: log k mixture component and the samples on it."""

    ratio_rad_per_m: Fitted
    coast_share: float  # NaN without a pedal signal
    reported_gear: int  # most frequent reported gear on the line (0: no gear signal)
    reported_share: float  # share of the line's samples with that reported gear
    slipping: bool = False
    """A slip mode (wide), not a line: the gear was only seen with the launch device open."""


@dataclass(frozen=True)
class Gear:
    """One identified gear: overall ratio (gear x final drive) for the assumed tyre radius."""

    gear: int
    overall_ratio: Fitted
    locked: bool
    """False: only seen with the converter (or clutch) slipping, ratio bracketed."""
    lines: tuple[int, ...]  # indices into DrivetrainFit.lines


@dataclass(frozen=True)
class DrivetrainFit:
    """What the drivetrain identification found, or why it could not."""

    status: str  # 'identified' or 'not identifiable: <reason>'
    tyre_radius_m: float
    tyre_radius_source: str
    gears: tuple[Gear, ...] = ()
    lines: tuple[Line, ...] = ()
    bic: tuple[tuple[int, float], ...] = ()
    components_chosen: int = 0
    steady_samples: int = 0
    moving_samples: int = 0
    off_line_share: float = math.nan
    """Share of the moving samples on no line (shifts, slip)."""
    slip_below_speed_mps: Fitted | None = None
    """Highest speed at which the engine ran off every line while coupled-looking (slip)."""
    tyre_scale: dict[str, Fitted] | None = None
    """Per wheel signal: wheel speed / vehicle speed signal."""
    idle_speed_rpm: Fitted | None = None
    max_speed_rpm: Fitted | None = None
    stall_speed_rpm: Fitted | None = None
    """Highest engine speed while creeping below MIN_SPEED_MPS (a lower bound of the stall
    speed; only written for a converter)."""
    notes: tuple[str, ...] = ()
    coast_source: str = ''
    """Which signals told the coast samples (engine possibly driven by the wheels)."""
    coast_samples: int = 0
    """Steady moving samples off the pedal or on the brake."""
    released_samples: int = 0
    """Coast samples below a coupled line by more than its residual: lock-up released off
    the pedal; dropped before the line fit."""
    held_samples: int = 0
    """Coast samples on a coupled line (the lock-up held on the overrun)."""
    lockup_released_off_pedal: bool | None = None
    """The lock-up opens off the pedal: more released than held coast samples, with at least
    MIN_LINE_SAMPLES of the larger kind; None: too few to tell."""
    overrun_slip: Fitted | None = None
    """Median slip 1 - engine / line speed of the released samples; None with fewer than
    MIN_LINE_SAMPLES of them."""
    release_signals: tuple[str, ...] = ()
    """With an overrun slip: the on/off signals (1: brake on / pedal released) that told the
    coast samples, which the written profile names as its converter release."""
    line_times_ns: tuple[np.ndarray, ...] = field(default=(), compare=False, repr=False)
    """Per line: the times of its samples [ns] (for the per-gear rate limits)."""

    @property
    def ok(self) -> bool:
        """True when gears were identified."""
        return self.status == 'identified'


def _sorted(s: Series) -> Series:
    order = np.argsort(s.time_ns, kind='stable')
    return Series(s.name, s.time_ns[order], s.value[order], s.lsb_si)


def _span_s(times_ns: np.ndarray, t0_ns: int) -> tuple[float, float]:
    if times_ns.shape[0] == 0:
        return math.nan, math.nan
    return float((times_ns.min() - t0_ns) / 1e9), float((times_ns.max() - t0_ns) / 1e9)


def _blocks(times_ns: np.ndarray) -> int:
    """Distinct 1 s blocks holding samples (the effective count of correlated samples)."""
    return max(1, int(np.unique(times_ns // 1_000_000_000).shape[0]))


def identify_drivetrain(batch: FrameBatch, roles: Roles, train_end_ns: int | None,
                        tyre_radius_m: float, tyre_radius_source: str) -> DrivetrainFit:
    """Gear ratios and related states from the training frames of ``batch``."""
    t0 = int(batch.time_ns.min()) if len(batch) else 0
    if train_end_ns is not None:
        batch = batch.take(np.nonzero(batch.time_ns < train_end_ns)[0])
    radius = tyre_radius_m
    scale = _tyre_scale(batch, roles, t0)
    if not roles.engine_speed:
        return DrivetrainFit('not identifiable: no engine-speed signal (no DBC or skeleton '
                             'names one)', radius, tyre_radius_source, tyre_scale=scale)
    if not roles.driven_wheels:
        return DrivetrainFit('not identifiable: no wheel-speed signal', radius,
                             tyre_radius_source, tyre_scale=scale)
    engine = _sorted(series(batch, roles.signals[roles.engine_speed], roles.engine_speed))
    wheels = [_sorted(series(batch, roles.signals[w], w)) for w in roles.driven_wheels]
    if len(engine) < MIN_LINE_SAMPLES:
        return DrivetrainFit(f'not identifiable: {len(engine)} engine-speed frames in the '
                             'training part', radius, tyre_radius_source, tyre_scale=scale)
    idle, redline = _engine_limits(engine, wheels, t0)
    stall = _stall(engine, wheels, t0)
    v, fresh = mean_at(wheels, engine.time_ns, int(MAX_AGE_S * 1e9))
    moving = fresh & (v > MIN_SPEED_MPS) & (engine.value > 0.0)
    t = engine.time_ns[moving]
    x = np.log(engine.value[moving] / v[moving])
    if x.shape[0] < MIN_LINE_SAMPLES:
        return DrivetrainFit(f'not identifiable: {x.shape[0]} engine frames while moving',
                             radius, tyre_radius_source, tyre_scale=scale,
                             idle_speed_rpm=idle, max_speed_rpm=redline)
    step = np.abs(np.diff(x))
    steady = np.ones(x.shape[0], bool)
    steady[1:] &= step < STEADY_STEP
    steady[:-1] &= step < STEADY_STEP
    xs, ts = x[steady], t[steady]
    coast, coast_source, coast_bits = _coast(batch, roles, wheels, ts)
    released, slip_values, held = _released(xs, coast)
    keep = ~released
    steady_idx = np.nonzero(steady)[0][keep]
    xs, ts = xs[keep], ts[keep]
    told = [n for n in (roles.pedal, *roles.pedal_released) if n and _has(batch, roles, n)]
    pedal = coast[keep].astype(float) if told else None
    gear_signal = _gear_at(batch, roles, ts)
    overrun = None
    if released.sum() >= MIN_LINE_SAMPLES:
        tr = t[steady][released]
        first, last = _span_s(tr, t0)
        overrun = Fitted(float(np.median(slip_values)),
                         float(np.std(slip_values) / math.sqrt(_blocks(tr))),
                         int(released.sum()), first, last,
                         'median of 1 - engine speed / the coupled line above it, on coast '
                         f'samples ({coast_source}) below that line by more than '
                         f'{OVERRUN_BAND_SD:g} robust sd and {STEADY_STEP:.0%}', '1')

    def done(fit: DrivetrainFit) -> DrivetrainFit:
        n = int(released.sum())
        verdict = None  # too few coast samples at a coupled line either way to tell
        if max(n, held) >= MIN_LINE_SAMPLES:
            verdict = n > held
        return replace(fit, coast_source=coast_source, coast_samples=int(coast.sum()),
                       released_samples=n, held_samples=held, overrun_slip=overrun,
                       lockup_released_off_pedal=verdict,
                       release_signals=coast_bits if verdict else ())

    fit, table = select_mixture(xs, MAX_COMPONENTS, MIN_SD, BIN_WIDTH)
    if fit is None:
        return done(DrivetrainFit('not identifiable: no steady engine/wheel ratio', radius,
                                  tyre_radius_source, tyre_scale=scale, idle_speed_rpm=idle,
                                  max_speed_rpm=redline))
    lines, members = _lines(fit, xs, ts, pedal, gear_signal, t0)
    if not lines:
        return done(DrivetrainFit('not identifiable: no narrow ratio line', radius,
                                  tyre_radius_source, bic=table, tyre_scale=scale,
                                  idle_speed_rpm=idle, max_speed_rpm=redline))
    gears, notes = _gears(lines, radius)
    on_line = np.zeros(x.shape[0], bool)
    vs = v[moving][steady][keep]
    slip_speeds: list[np.ndarray] = []
    slip_times: list[np.ndarray] = []
    for line, m in zip(lines, members, strict=True):
        if line.slipping:
            slip_speeds.append(vs[m])
            slip_times.append(ts[m])
        else:
            on_line[steady_idx[m]] = True
    slip = _slip_speed(slip_speeds, slip_times, t0)
    if overrun is not None:
        notes = (*notes, f'lock-up released off the pedal: {int(released.sum())} of '
                 f'{int(coast.sum())} coast samples ran below a coupled line (median slip '
                 f'{overrun.value:.2%}), left out of the line fit ({coast_source})')
    return done(DrivetrainFit(
        status='identified', tyre_radius_m=radius, tyre_radius_source=tyre_radius_source,
        gears=gears, lines=lines, bic=table, components_chosen=len(fit.components),
        steady_samples=int(xs.shape[0]), moving_samples=int(x.shape[0]),
        off_line_share=float(1.0 - on_line.mean()), slip_below_speed_mps=slip,
        tyre_scale=scale, idle_speed_rpm=idle, max_speed_rpm=redline, stall_speed_rpm=stall,
        notes=notes, line_times_ns=tuple(ts[m] for m in members)))


def _lines(fit: MixtureFit, xs: np.ndarray, ts: np.ndarray, pedal: np.ndarray | None,
           gear_signal: np.ndarray | None, t0: int) -> tuple[tuple[Line, ...],
                                                        list[np.ndarray]]:
    """Mixture components to ratio lines: components closer than MERGE_GAP are one line (a
    line that is not exactly Gaussian takes several components), then narrow, well-populated
    lines are kept, fastest ratio first."""
    resp = fit.responsibilities(xs)
    label = np.where(resp.max(axis=0) > 0.5, np.argmax(resp, axis=0), -1)
    groups: list[list[int]] = []
    for k, comp in enumerate(fit.components):  # sorted by mean
        if comp.sd > MAX_SLIP_SD:
            continue
        if groups and comp.mean - fit.components[groups[-1][-1]].mean < MERGE_GAP:
            groups[-1].append(k)
        else:
            groups.append([k])
    groups = _merge_slip_groups(fit, groups)
    lines: list[Line] = []
    members: list[np.ndarray] = []
    for group in groups:
        idx = np.nonzero(np.isin(label, group))[0]
        if idx.shape[0] < max(MIN_LINE_SAMPLES, MIN_WEIGHT * xs.shape[0]):
            continue
        vals = xs[idx]
        centre = float(np.median(vals))
        spread = 1.4826 * float(np.median(np.abs(vals - centre)))
        span = fit.components[group[-1]].mean - fit.components[group[0]].mean
        names = '+'.join(str(k + 1) for k in group)
        first, last = _span_s(ts[idx], t0)
        slipping = spread > MAX_LINE_SD or span > MERGE_GAP
        if slipping:
            # A smear, not a line: the converter (or clutch) slips. The least-slip edge is
            # the closest to the gear: the low edge in drive, the high edge on the overrun.
            coast_idx = pedal[idx] > 0.5 if pedal is not None else np.zeros(idx.shape, bool)
            edge_q = SLIP_EDGE if coast_idx.mean() < 0.5 else 1.0 - SLIP_EDGE
            edge = float(np.quantile(vals, edge_q))
            ratio = Fitted(math.exp(edge), abs(math.exp(centre) - math.exp(edge)),
                           int(idx.shape[0]), first, last,
                           f'{edge_q:.0%} quantile (least-slip edge) of a slip mode, mixture '
                           f'component(s) {names} of {len(fit.components)} (BIC), robust sd '
                           f'{spread:.2g}; uncertainty: edge to median', 'rad/m')
        else:
            ratio = Fitted(math.exp(centre),
                           math.exp(centre) * spread / math.sqrt(_blocks(ts[idx])),
                           int(idx.shape[0]), first, last,
                           f'median of mixture component(s) {names} of {len(fit.components)} '
                           f'(BIC), robust sd {spread:.2g} in log ratio', 'rad/m')
        coast = float(np.mean(pedal[idx])) if pedal is not None else math.nan
        rep, share = 0, math.nan
        if gear_signal is not None:
            g = gear_signal[idx].astype(np.int64)
            counts = np.bincount(np.clip(g, 0, 31), minlength=32)
            rep = int(np.argmax(counts))
            share = float(counts[rep] / max(1, idx.shape[0]))
        lines.append(Line(ratio, coast, rep, share, slipping))
        members.append(idx)
    order = sorted(range(len(lines)), key=lambda i: -lines[i].ratio_rad_per_m.value)
    return tuple(lines[i] for i in order), [members[i] for i in order]


def _is_slip(fit: MixtureFit, group: list[int]) -> bool:
    comps = [fit.components[k] for k in group]
    return (max(c.sd for c in comps) > MAX_LINE_SD
            or comps[-1].mean - comps[0].mean > MERGE_GAP)


def _merge_slip_groups(fit: MixtureFit, groups: list[list[int]]) -> list[list[int]]:
    """Neighbouring slip groups whose 2-sd ranges overlap are one gear's slip mode."""
    out: list[list[int]] = []
    for group in groups:
        if out and _is_slip(fit, out[-1]) and _is_slip(fit, group):
            a = fit.components[out[-1][-1]]
            b = fit.components[group[0]]
            if b.mean - 2 * b.sd < a.mean + 2 * a.sd:
                out[-1] = out[-1] + group
                continue
        out.append(group)
    return out


def _gears(lines: tuple[Line, ...], radius: float) -> tuple[tuple[Gear, ...], tuple[str, ...]]:
    """Lines to gears: open-converter drive/coast pairs merged (see the module doc)."""
    used: set[int] = set()
    gears: list[Gear] = []
    notes: list[str] = []
    for i, line in enumerate(lines):
        if i in used:
            continue
        pair = -1
        if (not line.slipping and not math.isnan(line.coast_share)
                and line.coast_share < MIN_SHARE):
            j = i + 1
            if j < len(lines) and j not in used:
                other = lines[j]
                gap = math.log(line.ratio_rad_per_m.value / other.ratio_rad_per_m.value)
                if (not other.slipping and other.coast_share > 1.0 - MIN_SHARE
                        and gap < MAX_PAIR_GAP):
                    pair = j
        r = line.ratio_rad_per_m
        if line.slipping:
            pair = -1
        if pair < 0:
            overall = Fitted(r.value * radius, r.uncertainty * radius, r.samples, r.first_s,
                             r.last_s, r.method + f'; x tyre radius {radius} m')
            gears.append(Gear(len(gears) + 1, overall, not line.slipping, (i,)))
            used.add(i)
            if line.slipping:
                notes.append(f'gear {len(gears)}: only seen slipping (converter open or '
                             f'clutch slipping): {overall.value:.4g} is the least-slip edge, '
                             f'not a measured line')
            continue
        o = lines[pair].ratio_rad_per_m
        mid = math.sqrt(r.value * o.value)
        half = 0.5 * (r.value - o.value)
        overall = Fitted(mid * radius, half * radius, r.samples + o.samples,
                         min(r.first_s, o.first_s), max(r.last_s, o.last_s),
                         'geometric mean of an open-converter drive line and its coast line '
                         f'(uncertainty: half their gap); x tyre radius {radius} m')
        gears.append(Gear(len(gears) + 1, overall, False, (i, pair)))
        used.update((i, pair))
        notes.append(f'gear {len(gears)}: seen only with the converter open (drive '
                     f'{r.value * radius:.4g}, coast {o.value * radius:.4g})')
    return tuple(gears), tuple(notes)


def _latest(batch: FrameBatch, roles: Roles, name: str, ts: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, float] | None:
    """``name``'s value as of each instant, whether it was fresh, and its full range (the
    DBC's maximum, else the largest value seen); None when the log has no such frame."""
    spec = roles.signals[name]
    s = _sorted(series(batch, spec, name))
    if len(s) == 0:
        return None
    full = spec.maximum if spec.maximum not in (None, 0.0) else float(np.max(s.value))
    value, ok = sample_at(s, ts, int(PEDAL_MAX_AGE_S * 1e9))
    return value, ok, abs(float(full or 1.0))


def _coast(batch: FrameBatch, roles: Roles, wheels: list[Series], ts: np.ndarray
           ) -> tuple[np.ndarray, str, tuple[str, ...]]:
    """Per sample: True where the engine may be driven by the wheels (brake on, pedal
    released, or, without a pedal signal, the car slowing), or where the signal that says so
    is stale; which signals said it; and the on/off bits among them (1: coast), which an
    IDS profile can name as a converter release."""
    coast = np.zeros(ts.shape[0], bool)
    used: list[str] = []
    bits: list[str] = []
    brake = _first_bit(batch, roles, roles.brake_switches, ts)
    if brake is not None:
        coast |= brake[0]
        used.append(f'{brake[1]} on')
        bits.append(brake[1])
    else:
        got = _latest(batch, roles, roles.brake_pressure, ts) if roles.brake_pressure else None
        if got is not None:
            coast |= (got[0] > BRAKE_ON * got[2]) | ~got[1]
            used.append(f'{roles.brake_pressure} > {BRAKE_ON:g} of {got[2]:g}')
    released = _first_bit(batch, roles, roles.pedal_released, ts)
    pedal = released is not None
    if released is not None:
        coast |= released[0]
        used.append(f'{released[1]} on')
        bits.append(released[1])
    got = _latest(batch, roles, roles.pedal, ts) if roles.pedal else None
    if got is not None:
        coast |= (got[0] <= COAST_PEDAL * got[2]) | ~got[1]
        used.append(f'{roles.pedal} <= {COAST_PEDAL:g} of {got[2]:g}')
        pedal = True
    if not pedal:
        coast |= _decelerating(wheels, ts)
        used.append(f'no pedal signal: driven wheels slowing over +-{DECEL_HALF_WINDOW_S:g} s')
    return coast, ', or '.join(used), tuple(bits)


def _first_bit(batch: FrameBatch, roles: Roles, names: Iterable[str], ts: np.ndarray
               ) -> tuple[np.ndarray, str] | None:
    """The first on/off signal of ``names`` the log holds: per sample, on or stale; its name."""
    for name in names:
        got = _latest(batch, roles, name, ts)
        if got is not None:
            return (got[0] > 0.5) | ~got[1], name
    return None


def _decelerating(wheels: list[Series], ts: np.ndarray) -> np.ndarray:
    """Per sample: the driven wheels' mean speed fell by more than one raw step over
    +- DECEL_HALF_WINDOW_S (or is not known there)."""
    half = int(DECEL_HALF_WINDOW_S * 1e9)
    age = int(MAX_AGE_S * 1e9)
    before, ok_b = mean_at(wheels, ts - half, age)
    after, ok_a = mean_at(wheels, ts + half, age)
    lsb = max(w.lsb_si for w in wheels)
    return (after - before < -lsb) | ~ok_b | ~ok_a


def _has(batch: FrameBatch, roles: Roles, name: str) -> bool:
    """The log holds frames of ``name``."""
    return len(series(batch, roles.signals[name], name)) > 0


def _released(xs: np.ndarray, coast: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Coast samples (log ratio ``xs``) whose engine ran below a coupled line by more than its
    residual and by less than MAX_OVERRUN_SLIP, on no other line: the lock-up released off
    the pedal. The coupled lines are the narrow ones of a fit on the drive samples alone
    (slip modes give no line: below them the converter is open anyway, and the pair logic
    uses those samples). Returns the mask over ``xs``, those samples' slip, and how many coast
    samples stayed on a coupled line (lock-up held on the overrun)."""
    none = np.zeros(xs.shape[0], bool)
    drive = ~coast
    if not coast.any() or drive.sum() < MIN_LINE_SAMPLES:
        return none, np.zeros(0), 0
    fit, _ = select_mixture(xs[drive], MAX_COMPONENTS, MIN_SD, BIN_WIDTH)
    if fit is None:
        return none, np.zeros(0), 0
    xd = xs[drive]
    lines, members = _lines(fit, xd, np.zeros(xd.shape[0], np.int64), None, None, 0)
    coupled = []
    for line, m in zip(lines, members, strict=True):
        if line.slipping:
            continue
        centre = float(np.median(xd[m]))
        sd = 1.4826 * float(np.median(np.abs(xd[m] - centre)))
        coupled.append((centre, max(STEADY_STEP, OVERRUN_BAND_SD * sd)))
    if not coupled:
        return none, np.zeros(0), 0
    centres = np.array([c for c, _ in coupled])
    bands = np.array([b for _, b in coupled])
    gap = centres[None, :] - xs[:, None]  # > 0: the sample runs below the line
    on_any = (np.abs(gap) <= bands[None, :]).any(axis=1)
    below = (gap > bands[None, :]) & (gap < MAX_OVERRUN_SLIP)
    released = coast & ~on_any & below.any(axis=1)
    # The slip against the nearest coupled line above the sample.
    nearest = np.where(below, gap, np.inf).min(axis=1)
    return released, 1.0 - np.exp(-nearest[released]), int((coast & on_any).sum())


def _gear_at(batch: FrameBatch, roles: Roles, ts: np.ndarray) -> np.ndarray | None:
    if not roles.gear:
        return None
    s = _sorted(series(batch, roles.signals[roles.gear], roles.gear))
    if len(s) == 0:
        return None
    value, ok = sample_at(s, ts, int(2e9))
    return np.where(ok, np.rint(value), 0)


def _slip_speed(speeds: list[np.ndarray], times: list[np.ndarray], t0: int
                ) -> Fitted | None:
    """Highest vehicle speed of the slip modes (90th percentile): below it the converter or
    clutch was seen open; None when no gear was seen slipping."""
    if not speeds:
        return None
    v = np.concatenate(speeds)
    t = np.concatenate(times)
    q = float(np.quantile(v, 0.9))
    first, last = _span_s(t, t0)
    return Fitted(q, float(np.std(v) / math.sqrt(_blocks(t))), int(v.shape[0]), first, last,
                  '90th percentile of the vehicle speed in the slip modes (gears seen only '
                  'with the converter or clutch open)', 'm/s')


def _engine_limits(engine: Series, wheels: list[Series], t0: int
                   ) -> tuple[Fitted | None, Fitted | None]:
    """Idle (median engine speed at standstill) and highest engine speed seen [rpm]."""
    rpm = engine.value * 60.0 / (2.0 * math.pi)
    v, fresh = mean_at(wheels, engine.time_ns, int(MAX_AGE_S * 1e9))
    still = fresh & (v < 0.1) & (rpm > 100.0)
    idle = None
    if still.sum() >= MIN_LINE_SAMPLES:
        first, last = _span_s(engine.time_ns[still], t0)
        idle = Fitted(float(np.median(rpm[still])),
                      float(np.std(rpm[still]) / math.sqrt(_blocks(engine.time_ns[still]))),
                      int(still.sum()), first, last, 'median engine speed at standstill',
                      'rpm')
    k = int(np.argmax(rpm))
    when = float((engine.time_ns[k] - t0) / 1e9)
    top = Fitted(float(rpm[k]), engine.lsb_si * 60.0 / (2.0 * math.pi), len(engine),
                 float((engine.time_ns[0] - t0) / 1e9), float((engine.time_ns[-1] - t0) / 1e9),
                 f'highest engine speed seen (at {when:.2f} s): a lower bound of the redline',
                 'rpm')
    return idle, top


def _stall(engine: Series, wheels: list[Series], t0: int) -> Fitted | None:
    """Highest engine speed below MIN_SPEED_MPS while moving (launch against the converter)."""
    v, fresh = mean_at(wheels, engine.time_ns, int(MAX_AGE_S * 1e9))
    creep = fresh & (v > 0.1) & (v < MIN_SPEED_MPS)
    if creep.sum() < MIN_LINE_SAMPLES:
        return None
    rpm = engine.value[creep] * 60.0 / (2.0 * math.pi)
    first, last = _span_s(engine.time_ns[creep], t0)
    return Fitted(float(rpm.max()), engine.lsb_si * 60.0 / (2.0 * math.pi), int(creep.sum()),
                  first, last, f'highest engine speed below {MIN_SPEED_MPS} m/s (a lower '
                  'bound of the stall speed)', 'rpm')


def _tyre_scale(batch: FrameBatch, roles: Roles, t0: int) -> dict[str, Fitted] | None:
    """Per wheel-speed signal: median wheel speed / vehicle speed while moving."""
    if not roles.vehicle_speed or not roles.wheel_speeds:
        return None
    ref = _sorted(series(batch, roles.signals[roles.vehicle_speed], roles.vehicle_speed))
    if len(ref) < MIN_LINE_SAMPLES:
        return None
    out: dict[str, Fitted] = {}
    for name in roles.wheel_speeds:
        w = _sorted(series(batch, roles.signals[name], name))
        vref, ok = sample_at(ref, w.time_ns, int(MAX_AGE_S * 1e9))
        use = ok & (vref > MIN_SPEED_MPS)
        if use.sum() < MIN_LINE_SAMPLES:
            continue
        r = w.value[use] / vref[use]
        first, last = _span_s(w.time_ns[use], t0)
        mad = float(np.median(np.abs(r - np.median(r)))) * 1.4826
        out[name] = Fitted(float(np.median(r)), mad / math.sqrt(_blocks(w.time_ns[use])),
                           int(use.sum()), first, last,
                           f'median of {name} / {roles.vehicle_speed} above '
                           f'{MIN_SPEED_MPS} m/s (robust sd {mad:.2g})')
    return out or None
