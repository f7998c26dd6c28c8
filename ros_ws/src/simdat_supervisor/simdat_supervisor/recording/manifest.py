"""The run manifest: what was run, with which software, and the SHA-256 of everything written.

Two runs can be compared from their manifests alone. Nothing here depends on the wall clock,
the host or the file-system order (files are listed sorted by relative path). Format 2 added
the Parquet tables, table row counts and the recording options; format 3 the manifest's digest
over its own canonical content (``manifest_sha256``: SHA-256 of the sorted, compact JSON of
every other key except ``signature``), checked on every read, so a hand edit is caught; a
folder of another format is refused rather than half-read. The digest detects edits, not a
forger who recomputes it: that is what the optional Ed25519 ``signature`` (integrity.py) is
for. Evidence moved aside by ``simdat recover`` (``damaged/``) is hashed under
``damaged_artifacts``, not ``artifacts``.
"""

from __future__ import annotations

import functools
import hashlib
import json
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

from simdat_supervisor.errors import RecordingError
from simdat_vehicle.outputs import write_text_atomic

MANIFEST_NAME = 'manifest.json'
MANIFEST_FORMAT = 3
DIGEST_KEY = 'manifest_sha256'
SIGNATURE_KEY = 'signature'
PROJECT_VERSION = '0.1.0'
DAMAGED_FOLDER = 'damaged'
# Distributions whose version can change recorded bytes or simulated values: mcap (records,
# chunking), zstandard (bundled libzstd: chunk bytes), rosbags (CDR), pyarrow (Parquet, its
# version is the file's created_by), PyYAML (metadata.yaml), the simulation libraries.
BYTE_SHAPING_DISTRIBUTIONS = ('cantools', 'gymnasium', 'highway-env', 'mcap',
                              'mcap-ros2-support', 'numpy', 'pyarrow', 'python-can', 'PyYAML',
                              'rosbags', 'zstandard')


def file_sha256(path: Path) -> str:
    """SHA-256 (hex) of a file, read in chunks."""
    digest = hashlib.sha256()
    with open(path, 'rb') as stream:
        for block in iter(lambda: stream.read(1 << 20), b''):
            digest.update(block)
    return digest.hexdigest()


def dependency_versions() -> dict[str, str]:
    """Versions of everything that shapes recorded bytes (the pinned libraries, Python, the
    project)."""
    return dict(_installed_versions())


@functools.lru_cache(maxsize=1)
def _installed_versions() -> tuple[tuple[str, str], ...]:
    # Looked up once per process: importlib.metadata scans sys.path (~4 ms a run), and the
    # modules a process has imported do not change version under it.
    # CPython's float repr and hashing of the libraries above are stable, but record it anyway.
    versions = {'simdat-av': PROJECT_VERSION, 'python': platform.python_version()}
    for name in BYTE_SHAPING_DISTRIBUTIONS:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = 'absent'
    return tuple(versions.items())


def artifact_hashes(run_dir: Path, *, damaged: bool = False) -> dict[str, str]:
    """SHA-256 of every file of the run (or of its ``damaged/`` folder), by relative path."""
    hashes = {}
    for path in sorted(run_dir.rglob('*')):
        relative = path.relative_to(run_dir)
        if not path.is_file() or relative.as_posix() == MANIFEST_NAME:
            continue
        if (relative.parts[0] == DAMAGED_FOLDER) == damaged:
            hashes[relative.as_posix()] = file_sha256(path)
    return hashes


def canonical_bytes(manifest: dict[str, Any]) -> bytes:
    """The bytes the digest and the signature cover: every key but those two, canonical JSON."""
    content = {k: v for k, v in manifest.items() if k not in (DIGEST_KEY, SIGNATURE_KEY)}
    return json.dumps(content, sort_keys=True, separators=(',', ':'),
                      ensure_ascii=True).encode('ascii')


def manifest_digest(manifest: dict[str, Any]) -> str:
    """SHA-256 (hex) of ``canonical_bytes(manifest)``."""
    return hashlib.sha256(canonical_bytes(manifest)).hexdigest()


def store_manifest(run_dir: Path, manifest: dict[str, Any]) -> Path:
    """Write ``manifest`` with a fresh self-digest, atomically."""
    manifest = {**manifest, DIGEST_KEY: manifest_digest(manifest)}
    path = run_dir / MANIFEST_NAME
    write_text_atomic(path, json.dumps(manifest, indent=2, sort_keys=True) + '\n')
    return path


def write_manifest(run_dir: Path, fields: dict[str, Any], streams: dict[str, str]) -> Path:
    """Write the run's manifest (with its self-digest) atomically; returns its path."""
    fields = {k: v for k, v in fields.items() if k not in (DIGEST_KEY, SIGNATURE_KEY)}
    manifest = {
        'format': MANIFEST_FORMAT,
        **fields,
        'versions': dependency_versions(),
        'streams': streams,
        'artifacts': artifact_hashes(run_dir),
    }
    if isinstance(fields.get('scenario'), str):
        manifest['scenario_sha256'] = hashlib.sha256(fields['scenario'].encode()).hexdigest()
    damaged = artifact_hashes(run_dir, damaged=True)
    if damaged:
        manifest['damaged_artifacts'] = damaged
    return store_manifest(run_dir, manifest)


def read_manifest(run_dir: Path) -> dict[str, Any]:
    """The run's manifest, as written (RecordingError naming the file if missing or unreadable)."""
    path = run_dir / MANIFEST_NAME
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError as err:
        raise RecordingError(f'{run_dir}: no {MANIFEST_NAME} (not a finished SimDAT-AV run)') \
            from err
    except (OSError, json.JSONDecodeError) as err:
        raise RecordingError(f'{path}: unreadable manifest: {err}') from err
    if not isinstance(manifest, dict) or manifest.get('format') != MANIFEST_FORMAT:
        found = manifest.get('format') if isinstance(manifest, dict) else None
        raise RecordingError(f'{path}: run folder of manifest format {found!r}, this version '
                             f'reads format {MANIFEST_FORMAT} (record it again or use the '
                             'matching SimDAT-AV version)')
    missing = [key for key in ('streams', 'artifacts', 'ticks', 'tick_period_ns', DIGEST_KEY)
               if key not in manifest]
    if missing:
        raise RecordingError(f'{path}: manifest lacks {", ".join(missing)}')
    if manifest[DIGEST_KEY] != manifest_digest(manifest):
        raise RecordingError(f'{path}: the manifest does not match its own digest '
                             f'({DIGEST_KEY}): it was edited after the run wrote it')
    return manifest
