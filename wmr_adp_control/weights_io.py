"""
Critic weights file: JSON with the 10 weights and metadata, written atomically (DESIGN 9).

Layout::

    {"format": "wmr_adp_control/critic_weights", "version": 1,
     "basis": ["X0X0", ..., "X3X3"], "weights": [10 numbers],
     "metadata": {...free-form: method, sim time, steps, saved_at...}}

``save_weights`` writes a temporary file in the target's directory, flushes and
fsyncs it, then ``os.replace``s it over the target (and fsyncs the directory),
so a crash leaves either the old or the new file, never a torn one.
No ROS import.
"""
from __future__ import annotations

import json
import math
import os
import tempfile
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

from wmr_adp_control.interfaces import CRITIC_WEIGHT_FIELDS

__all__ = ['FORMAT', 'VERSION', 'WeightsFileError', 'save_weights', 'load_weights',
           'weights_document']

FORMAT = 'wmr_adp_control/critic_weights'
VERSION = 1


class WeightsFileError(ValueError):
    """The weights file cannot be read or is not a valid weights file (message names it)."""


def _check_weights(weights: Sequence[Any], where: str) -> Tuple[float, ...]:
    if not isinstance(weights, (list, tuple)) or len(weights) != len(CRITIC_WEIGHT_FIELDS):
        raise WeightsFileError(f"{where}: 'weights' must be a list of "
                               f'{len(CRITIC_WEIGHT_FIELDS)} numbers')
    out = []
    for w in weights:
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w):
            raise WeightsFileError(f"{where}: 'weights' must be finite numbers, got {w!r}")
        out.append(float(w))
    return tuple(out)


def weights_document(weights: Sequence[float], metadata: Optional[Mapping[str, Any]] = None
                     ) -> Dict[str, Any]:
    """Build the JSON document for ``weights`` (validated)."""
    return {'format': FORMAT, 'version': VERSION, 'basis': list(CRITIC_WEIGHT_FIELDS),
            'weights': list(_check_weights(list(weights), 'weights')),
            'metadata': dict(metadata or {})}


def save_weights(path: str, weights: Sequence[float],
                 metadata: Optional[Mapping[str, Any]] = None) -> None:
    """
    Write the weights file atomically (temp file in the same directory + os.replace).

    Raises
    ------
    WeightsFileError
        Invalid weights. OSError propagates (disk full, no permission).

    """
    text = json.dumps(weights_document(weights, metadata), indent=2, sort_keys=True) + '\n'
    target = os.path.abspath(path)
    directory = os.path.dirname(target)
    fd, tmp = tempfile.mkstemp(prefix='.' + os.path.basename(target) + '.', suffix='.tmp',
                               dir=directory)
    try:
        with os.fdopen(fd, 'w', encoding='utf-8') as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    try:  # make the rename durable; not possible everywhere (e.g. some network mounts)
        dfd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


def load_weights(path: str) -> Tuple[Tuple[float, ...], Dict[str, Any]]:
    """
    ``(weights, metadata)`` from a weights file.

    Raises
    ------
    WeightsFileError
        Unreadable file, malformed JSON, wrong format/version/basis, bad weights.

    """
    try:
        with open(path, 'r', encoding='utf-8') as fh:
            doc = json.load(fh)
    except OSError as exc:
        raise WeightsFileError(f'{path}: cannot read: {exc.strerror}') from exc
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise WeightsFileError(f'{path}: not a JSON weights file: {exc}') from exc
    if not isinstance(doc, dict) or doc.get('format') != FORMAT:
        raise WeightsFileError(f'{path}: not a critic weights file (format must be {FORMAT!r})')
    if doc.get('version') != VERSION:
        raise WeightsFileError(f"{path}: unsupported version {doc.get('version')!r} "
                               f'(expected {VERSION})')
    if doc.get('basis') != list(CRITIC_WEIGHT_FIELDS):
        raise WeightsFileError(f"{path}: basis {doc.get('basis')!r} differs from "
                               f'{list(CRITIC_WEIGHT_FIELDS)}')
    weights = _check_weights(doc.get('weights'), path)
    meta = doc.get('metadata', {})
    if not isinstance(meta, dict):
        raise WeightsFileError(f"{path}: 'metadata' must be a mapping")
    return weights, meta
