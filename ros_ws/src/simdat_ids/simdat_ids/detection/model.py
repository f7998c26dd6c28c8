"""The calibrated IDS model: every rule's learned parameters and their provenance.

Calibration (paper VI-B): each continuous tolerance eps is the 99th percentile (profile
``calibration.quantile``) of the benign residuals of a training set. The file is JSON with
sorted keys and repr floats, so the same training set gives the same bytes.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import MISSING, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.profile import Profile
from simdat_ids.errors import ModelFileError
from simdat_ids.rules import burst, clock_offset, integrity, kinematic, periodicity, range_rule
from simdat_ids.rules.features import Features
from simdat_ids.rules.secoc_rule import SecOcModel
from simdat_ids.rules.shift_cause import ShiftCauseModel
from simdat_vehicle.outputs import write_bytes_atomic

FORMAT = 'simdat-ids-model/1'


@dataclass(frozen=True)
class Provenance:
    """What a model was trained on: source, its SHA-256, frames and time span [ns], profile."""
    source: str  # training log file name ('' for in-memory data)
    sha256: str  # of the training log file ('' for in-memory data)
    frames: int
    start_ns: int
    end_ns: int
    profile: str


@dataclass(frozen=True)
class Model:
    """A trained IDS model: the fitted tolerances of every rule and its provenance."""
    provenance: Provenance
    periodicity: periodicity.PeriodicityModel
    range: range_rule.RangeModel
    burst: burst.BurstModel
    kinematic: kinematic.KinematicModel
    secoc: SecOcModel = SecOcModel()
    clock_offset: clock_offset.ClockOffsetModel | None = None  # fit.periodicity clock_offset
    integrity: integrity.IntegrityModel | None = None  # with the profile's integrity: entries

    def to_json_bytes(self) -> bytes:
        """The model as canonical JSON bytes (sorted keys, so the file is reproducible)."""
        kin: dict[str, Any] = {
            'engine_tol_radps': self.kinematic.engine_tol_radps,
            'group_tol': self.kinematic.group_tol,
            'rate_tol': self.kinematic.rate_tol,
        }
        if self.kinematic.shift_cause is not None:  # only with a shift_cause profile
            kin['shift_cause'] = vars_of(self.kinematic.shift_cause)
        doc = {
            'format': FORMAT,
            'provenance': vars_of(self.provenance),
            'periodicity': _arrays(self.periodicity),
            'range': _arrays(self.range),
            'burst': _arrays(self.burst),
            'kinematic': kin,
            'secoc': {'keys': list(self.secoc.keys), 'enforced': list(self.secoc.enforced)},
        }
        if self.clock_offset is not None:
            doc['clock_offset'] = _arrays(self.clock_offset)
        if self.integrity is not None:
            doc['integrity'] = {key: list(value) for key, value in vars_of(self.integrity).items()}
        text = json.dumps(doc, sort_keys=True, indent=1, allow_nan=True)
        return (text + '\n').encode()

    def save(self, path: str | Path) -> None:
        """Write the model JSON atomically (temporary file, fsync, rename)."""
        write_bytes_atomic(Path(path), self.to_json_bytes())

    @staticmethod
    def from_json_bytes(raw: bytes, where: str = '<bytes>') -> Model:
        """A model from JSON bytes (ModelFileError naming where on a bad or foreign file)."""
        try:
            doc = json.loads(raw)
        except (UnicodeDecodeError, json.JSONDecodeError) as err:
            raise ModelFileError(f'{where}: not a JSON model file: {err}') from err
        if not isinstance(doc, dict) or doc.get('format') != FORMAT:
            raise ModelFileError(f'{where}: key "format" must be {FORMAT!r}')
        try:
            kin = doc['kinematic']
            sec = doc.get('secoc') or {}
            return Model(
                provenance=Provenance(**doc['provenance']),
                periodicity=_unarrays(periodicity.PeriodicityModel, doc['periodicity']),
                range=_unarrays(range_rule.RangeModel, doc['range']),
                burst=_unarrays(burst.BurstModel, doc['burst']),
                kinematic=kinematic.KinematicModel(
                    kin['engine_tol_radps'], dict(kin['group_tol']), dict(kin['rate_tol']),
                    None if kin.get('shift_cause') is None
                    else ShiftCauseModel(**{**kin['shift_cause'], 'noise': tuple(
                        kin['shift_cause']['noise'])}),
                ),
                secoc=SecOcModel(tuple(int(k) for k in sec.get('keys', ())),
                                 tuple(bool(e) for e in sec.get('enforced', ()))),
                clock_offset=(None if doc.get('clock_offset') is None else
                              _unarrays(clock_offset.ClockOffsetModel, doc['clock_offset'])),
                integrity=(None if doc.get('integrity') is None else integrity.IntegrityModel(
                    **{key: tuple(value) for key, value in doc['integrity'].items()})),
            )
        except (KeyError, TypeError, ValueError) as err:
            raise ModelFileError(f'{where}: missing or invalid key: {err}') from err

    @staticmethod
    def load(path: str | Path) -> Model:
        """A model from its file (ModelFileError naming the file)."""
        try:
            raw = Path(path).read_bytes()
        except OSError as err:
            raise ModelFileError(f'{path}: cannot read: {err.strerror}') from err
        return Model.from_json_bytes(raw, str(path))


# A secured message is enforced when this share of its benign training PDUs verified.
SECOC_ENFORCE_FRACTION = 0.99


def secoc_model(counts: dict[int, tuple[int, int]]) -> SecOcModel:
    """From (frames, authentic) per secured key, summed over the training runs."""
    keys = tuple(sorted(counts))
    return SecOcModel(keys, tuple(
        counts[k][0] > 0 and counts[k][1] >= SECOC_ENFORCE_FRACTION * counts[k][0]
        for k in keys))


def calibrate(
    batch: FrameBatch, profile: Profile, source: str = '', sha256: str = '',
    secoc_counts: dict[int, tuple[int, int]] | None = None, fold: np.ndarray | None = None,
) -> Model:
    """Learn every rule's parameters from benign frames; ``fold`` numbers each frame's
    training fold (its capture when several are pooled; None: two halves in time), for the
    rules that decide a switch by cross-validation on the training frames."""
    feat = Features.of(batch)
    start = int(batch.time_ns[0]) if len(batch) else 0
    end = int(batch.time_ns[-1]) if len(batch) else 0
    per = periodicity.calibrate(feat, profile)
    offsets = (clock_offset.calibrate(feat, profile)
               if profile.fit.periodicity == 'clock_offset' else None)
    return Model(
        provenance=Provenance(source, sha256, len(batch), start, end, profile.name),
        periodicity=per,
        range=range_rule.calibrate(feat, profile, fold=fold),
        burst=burst.calibrate(feat, profile),
        kinematic=kinematic.calibrate(feat, profile),
        secoc=secoc_model(secoc_counts or {}),
        clock_offset=offsets,
        integrity=integrity.calibrate(feat, profile),
    )


def file_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def vars_of(obj: Any) -> dict[str, Any]:
    """The fields of a dataclass instance as a dict."""
    return {k: getattr(obj, k) for k in obj.__dataclass_fields__}


def _arrays(obj: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, spec in obj.__dataclass_fields__.items():
        v = getattr(obj, k)
        if v is None and spec.default is None:
            continue  # an optional part the model does not have: no key (older files match)
        if isinstance(v, np.ndarray):
            out[k] = {'dtype': v.dtype.str, 'shape': list(v.shape), 'values': v.ravel().tolist()}
        elif isinstance(v, tuple):
            out[k] = list(v)
        else:
            out[k] = v
    return out


def _unarrays(cls: Any, doc: dict[str, Any]) -> Any:
    kwargs: dict[str, Any] = {}
    for k, spec in cls.__dataclass_fields__.items():
        if k not in doc and spec.default is not MISSING:
            continue  # a field added later, with its default (an older model file)
        v = doc[k]
        if isinstance(v, dict) and 'dtype' in v:
            arr = np.array(v['values'], dtype=np.dtype(v['dtype']))
            kwargs[k] = arr.reshape(v['shape'])
        elif isinstance(v, list):
            kwargs[k] = tuple(v)
        else:
            kwargs[k] = v
    return cls(**kwargs)
