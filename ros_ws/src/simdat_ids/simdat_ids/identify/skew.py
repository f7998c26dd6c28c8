"""Group ids by shared clock skew: one group per sending ECU (Cho & Shin, USENIX Sec. 2016).

Every cyclic message of one ECU is timed by that ECU's oscillator, so their skews (measured
period / nominal period - 1) agree within their standard errors, while two ECUs' crystals
differ by tens of ppm. The per-id estimates are sorted and cut where the next one is not
compatible with the running group: |s - mean_g| > Z x sqrt(se^2 + se_g^2 + FLOOR^2), with the
inverse-variance mean of the group and its standard error. Z is a fixed two-sided 0.1 %
normal quantile (no data chosen it). FLOOR_PPM is what the standard errors leave out: the
arbitration wait changes with the bus load over a drive and tilts each id's line a little
(on the simulator's default drive, seed 42, the three SENSOR ids of one clock measure
+37.4, +37.6 and +38.6 ppm with standard errors of 0.1-0.4 ppm; `simdat run` + `simdat export`,
then identify_network). Two ECUs must differ by more than about 2 ppm to be told apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Z = 3.29
FLOOR_PPM = 0.5


@dataclass(frozen=True)
class SkewGroup:
    """Ids that share one clock: their inverse-variance mean skew [ppm] and its se."""

    name: str
    keys: tuple[int, ...]
    skew_ppm: float
    skew_se_ppm: float


def group_by_skew(items: list[tuple[int, float, float]]) -> tuple[SkewGroup, ...]:
    """Groups of (key, skew ppm, se ppm) items; names ECU1.. in order of skew, keys sorted."""
    usable = sorted((s, se, k) for k, s, se in items
                    if math.isfinite(s) and math.isfinite(se) and se > 0)
    groups: list[list[tuple[float, float, int]]] = []
    for s, se, k in usable:
        if groups:
            mean, mean_se = _mean(groups[-1])
            if abs(s - mean) <= Z * math.sqrt(se ** 2 + mean_se ** 2 + FLOOR_PPM ** 2):
                groups[-1].append((s, se, k))
                continue
        groups.append([(s, se, k)])
    out = []
    for n, members in enumerate(groups, 1):
        mean, mean_se = _mean(members)
        out.append(SkewGroup(f'ECU{n}', tuple(sorted(k for _, _, k in members)), mean, mean_se))
    return tuple(out)


def _mean(members: list[tuple[float, float, int]]) -> tuple[float, float]:
    w = [1.0 / se ** 2 for _, se, _ in members]
    total = sum(w)
    return sum(wi * s for wi, (s, _, _) in zip(w, members, strict=True)) / total, \
        math.sqrt(1.0 / total)
