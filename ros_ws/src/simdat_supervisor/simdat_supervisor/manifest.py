"""The run manifest: what was run, with which software, and the SHA-256 of everything written.

Two runs can be compared from their manifests alone. Nothing here depends on the wall clock,
the host or the file-system order (files are listed sorted by relative path).
"""

from __future__ import annotations

import hashlib
import json
from importlib import metadata
from pathlib import Path
from typing import Any

from simdat_supervisor.errors import RecordingError

MANIFEST_NAME = 'manifest.json'
MANIFEST_FORMAT = 1
PROJECT_VERSION = '0.1.0'
# Distributions whose version can change recorded bytes or simulated values.
BYTE_SHAPING_DISTRIBUTIONS = ('cantools', 'highway-env', 'mcap', 'numpy', 'pyarrow',
                              'python-can', 'rosbags', 'zstandard')


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, 'rb') as stream:
        for block in iter(lambda: stream.read(1 << 20), b''):
            digest.update(block)
    return digest.hexdigest()


def dependency_versions() -> dict[str, str]:
    versions = {'simdat-av': PROJECT_VERSION}
    for name in BYTE_SHAPING_DISTRIBUTIONS:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = 'absent'
    return versions


def artifact_hashes(run_dir: Path) -> dict[str, str]:
    return {path.relative_to(run_dir).as_posix(): file_sha256(path)
            for path in sorted(run_dir.rglob('*'))
            if path.is_file() and path.name != MANIFEST_NAME}


def write_manifest(run_dir: Path, fields: dict[str, Any], streams: dict[str, str]) -> Path:
    manifest = {
        'format': MANIFEST_FORMAT,
        **fields,
        'versions': dependency_versions(),
        'streams': streams,
        'artifacts': artifact_hashes(run_dir),
    }
    path = run_dir / MANIFEST_NAME
    path.write_text(json.dumps(manifest, indent=2, sort_keys=True) + '\n')
    return path


def read_manifest(run_dir: Path) -> dict[str, Any]:
    path = run_dir / MANIFEST_NAME
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError as err:
        raise RecordingError(f'{run_dir}: no {MANIFEST_NAME} (not a finished SimDAT-AV run)') \
            from err
    except (OSError, json.JSONDecodeError) as err:
        raise RecordingError(f'{path}: unreadable manifest: {err}') from err
    if manifest.get('format') != MANIFEST_FORMAT:
        raise RecordingError(f'{path}: manifest format {manifest.get("format")!r}, this '
                             f'version reads {MANIFEST_FORMAT}')
    return manifest
