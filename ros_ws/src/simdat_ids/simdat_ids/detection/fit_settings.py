"""How a profile's tolerances are fitted, and which timing rule runs: the ``fit:`` section.

Keys (all optional; without the section a profile keeps the paper's calibration)::

    fit:
      method: tail                  # quantile: per-frame quantile (paper VI-B, 99th);
                                    # tail: exponential tail of the benign residuals
      false_alarm_per_frame: 1.0e-6 # tail: exceedance probability per frame and check
      tail_fraction: 0.1            # tail: share of the largest residuals the tail is fit on
      tail_confidence: 0.95         # tail: the tail's scale at this one-sided upper confidence
                                    # bound (0: the estimate itself)
      periodicity: clock_offset     # inter_arrival: each gap on its own (paper);
                                    # clock_offset: per-id slot grid tracked over time
      offset_block_s: 0.5           # clock_offset: the grid is re-estimated every block [s]
      event_gap_s: 1.0              # alerts of one rule on one id closer than this are one
                                    # alert event [s]
      clock_drift: false            # clock_offset: the CUSUM of each id's grid phase steps
                                    # (a masquerading ECU on another clock); fitted only by
                                    # training on several captures, kept per id where it
                                    # raises no alarm on a capture left out
      jitter_tracking: false        # clock_offset: each id's tolerances widen with its recent
                                    # jitter over its trained jitter (never narrow)

Parsed here (not in profile.py) so the profile schema can take the section as it is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from simdat_ids.errors import ProfileError

METHODS = ('quantile', 'tail')
PERIODICITY_METHODS = ('inter_arrival', 'clock_offset')


@dataclass(frozen=True)
class FitSettings:
    """The ``fit:`` section of a profile; the defaults are the paper's calibration."""

    method: str = 'quantile'
    false_alarm_per_frame: float = 1e-6
    tail_fraction: float = 0.1
    tail_confidence: float = 0.0
    periodicity: str = 'inter_arrival'
    offset_block_s: float = 0.5
    event_gap_s: float = 1.0
    clock_drift: bool = False
    jitter_tracking: bool = False

    @property
    def tail(self) -> bool:
        """True when tolerances come from the tail fit (the new rule set)."""
        return self.method == 'tail'


_KEYS = {
    'method': str, 'false_alarm_per_frame': float, 'tail_fraction': float,
    'tail_confidence': float, 'periodicity': str, 'offset_block_s': float, 'event_gap_s': float,
    'clock_drift': bool, 'jitter_tracking': bool,
}


def parse_fit(doc: Any, where: str) -> FitSettings:
    """The ``fit:`` mapping of a profile (None = defaults); one-line errors naming the key."""
    if doc is None:
        return FitSettings()
    if not isinstance(doc, dict):
        raise ProfileError(f'{where}: fit must be a mapping')
    values: dict[str, Any] = {}
    for key, value in doc.items():
        kind = _KEYS.get(str(key))
        if kind is None:
            raise ProfileError(f'{where}: fit.{key}: unknown key (known: {", ".join(_KEYS)})')
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
            raise ProfileError(f'{where}: fit.{key} must be {kind.__name__}, got {value!r}')
        values[str(key)] = value
    settings = FitSettings(**values)
    if settings.method not in METHODS:
        raise ProfileError(f'{where}: fit.method must be one of {METHODS}, got '
                           f'{settings.method!r}')
    if settings.periodicity not in PERIODICITY_METHODS:
        raise ProfileError(f'{where}: fit.periodicity must be one of {PERIODICITY_METHODS}, '
                           f'got {settings.periodicity!r}')
    if not 0.0 < settings.false_alarm_per_frame < settings.tail_fraction < 1.0:
        raise ProfileError(f'{where}: fit needs 0 < false_alarm_per_frame < tail_fraction < 1')
    if not 0.0 <= settings.tail_confidence < 1.0:
        raise ProfileError(f'{where}: fit.tail_confidence must be in [0, 1), got '
                           f'{settings.tail_confidence!r}')
    if settings.offset_block_s <= 0 or settings.event_gap_s < 0:
        raise ProfileError(f'{where}: fit.offset_block_s must be > 0 and event_gap_s >= 0')
    return settings
