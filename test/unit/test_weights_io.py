"""Critic weights file: round trip, atomic replacement, clear errors (weights_io)."""
from __future__ import annotations

import json
import os

import pytest

from wmr_adp_control.interfaces import CRITIC_WEIGHT_FIELDS
from wmr_adp_control.weights_io import (FORMAT, load_weights, save_weights, VERSION,
                                        weights_document, WeightsFileError)

W = [16.69, 0.0, 12.49, 0.0, 19.22, 0.0, 24.99, 9.86, 0.0, 53.87]


def test_round_trip_with_metadata(tmp_path):
    path = tmp_path / 'w.json'
    save_weights(str(path), W, {'method': 'dob_adp', 'controller_steps': 12})
    weights, meta = load_weights(str(path))
    assert weights == tuple(W)
    assert meta == {'method': 'dob_adp', 'controller_steps': 12}
    doc = json.loads(path.read_text())
    assert doc['format'] == FORMAT and doc['version'] == VERSION
    assert doc['basis'] == list(CRITIC_WEIGHT_FIELDS)


def test_exact_floats_survive(tmp_path):
    w = [0.1 + 0.2, 1e-300, -1.2345678901234567e10, 3.0, 0.0, -0.0, 2.0 ** -52, 7.0, 8.0, 9.0]
    path = tmp_path / 'w.json'
    save_weights(str(path), w)
    assert load_weights(str(path))[0] == tuple(w)


def test_replace_is_atomic_and_leaves_no_temp_files(tmp_path):
    path = tmp_path / 'w.json'
    save_weights(str(path), W)
    save_weights(str(path), [w + 1 for w in W])
    assert load_weights(str(path))[0] == tuple(w + 1 for w in W)
    assert os.listdir(tmp_path) == ['w.json']


def test_failed_save_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / 'w.json'
    save_weights(str(path), W)
    with pytest.raises(WeightsFileError):
        save_weights(str(path), W[:9])           # invalid: nothing written
    with pytest.raises(WeightsFileError):
        save_weights(str(path), W[:9] + [float('nan')])

    def broken_replace(src, dst):
        raise OSError(28, 'No space left on device')

    monkeypatch.setattr(os, 'replace', broken_replace)
    with pytest.raises(OSError):
        save_weights(str(path), [0.0] * 10)
    monkeypatch.undo()
    assert load_weights(str(path))[0] == tuple(W)
    assert os.listdir(tmp_path) == ['w.json']    # the temp file was removed


def _write(tmp_path, doc):
    path = tmp_path / 'w.json'
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return str(path)


@pytest.mark.parametrize('doc, message', [
    ('{not json', 'not a JSON weights file'),
    ([1, 2, 3], 'not a critic weights file'),
    ({'format': 'other'}, 'not a critic weights file'),
    ({'format': FORMAT, 'version': 99}, 'unsupported version 99'),
    ({'format': FORMAT, 'version': VERSION, 'basis': ['a']}, 'basis'),
    ({'format': FORMAT, 'version': VERSION, 'basis': list(CRITIC_WEIGHT_FIELDS),
      'weights': [1.0] * 9}, '10 numbers'),
    ({'format': FORMAT, 'version': VERSION, 'basis': list(CRITIC_WEIGHT_FIELDS),
      'weights': [1.0] * 9 + ['x']}, 'finite numbers'),
    ({'format': FORMAT, 'version': VERSION, 'basis': list(CRITIC_WEIGHT_FIELDS),
      'weights': [1.0] * 9 + [True]}, 'finite numbers'),
    ('{"format": "%s", "version": 1, "basis": %s, "weights": [1,1,1,1,1,1,1,1,1,NaN]}'
     % (FORMAT, json.dumps(list(CRITIC_WEIGHT_FIELDS))), 'finite numbers'),
    ({'format': FORMAT, 'version': VERSION, 'basis': list(CRITIC_WEIGHT_FIELDS),
      'weights': [1.0] * 10, 'metadata': [1]}, 'metadata'),
])
def test_invalid_files_are_refused_with_the_reason(tmp_path, doc, message):
    path = _write(tmp_path, doc)
    with pytest.raises(WeightsFileError, match=message) as info:
        load_weights(path)
    assert path in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(WeightsFileError, match='cannot read'):
        load_weights(str(tmp_path / 'absent.json'))


def test_document_validates():
    assert weights_document(W)['weights'] == W
    with pytest.raises(WeightsFileError):
        weights_document([1.0] * 11)
