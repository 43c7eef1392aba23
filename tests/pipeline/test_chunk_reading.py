"""ChunkStore.column keeps chunk files open between columns (a summary reads every column of
every chunk; reopening each .npz for each column parsed its index of a few hundred arrays
every time: 1.1 ms a read against 0.15 ms, measured on transport-aided's 238 arrays). The
oracle is numpy's own np.load of each file; the store is made directly, with no run."""

from __future__ import annotations

import os

import numpy as np
import pytest

from oscbudget.errors import ResultsError
from oscbudget.montecarlo import chunks
from oscbudget.montecarlo.chunks import KINDS, ChunkStore


def _chunk(start, stop, scale=1.0):
    n = stop - start
    out = {k: {} for k in KINDS}
    out["in"]["gyro.x_c"] = scale * np.arange(start, stop, dtype=float)
    out["m"]["ins.tilt_peak"] = scale * np.arange(start, stop, dtype=float) ** 2
    out["cep"]["ins.position_error_final@3"] = np.full(n, scale)
    return out


def _store(tmp_path, spans):
    st = ChunkStore(tmp_path)
    st.path.mkdir(parents=True)
    for a, b in spans:
        st.save(a, b, _chunk(a, b))
    return st


def _oracle(st, spans, key):
    parts = []
    for a, b in spans:
        with np.load(st.path / f"chunk-{a:012d}-{b:012d}.npz") as z:
            parts.append(z[key])
    return np.concatenate(parts)


def test_columns_over_more_chunks_than_are_kept_open_are_numpys(tmp_path, monkeypatch):
    monkeypatch.setattr(chunks, "OPEN_FILES", 3)
    spans = [(10 * i, 10 * i + 10) for i in range(7)]
    st = _store(tmp_path, spans)
    for _ in range(2):  # the second pass reads kept and reopened files alike
        for kind, name in (("in", "gyro.x_c"), ("m", "ins.tilt_peak"), ("cep", "ins.position_error_final@3")):
            np.testing.assert_array_equal(st.column(kind, name, spans), _oracle(st, spans, f"{kind}:{name}"))
        assert len(st._reading) <= 3
    st.close()
    assert not st._reading


def test_a_chunk_replaced_since_it_was_read_is_read_again(tmp_path):
    spans = [(0, 5), (5, 9)]
    st = _store(tmp_path, spans)
    before = st.column("m", "ins.tilt_peak", spans)
    st.save(5, 9, _chunk(5, 9, scale=2.0))  # a resume or another run writes the file anew
    after = st.column("m", "ins.tilt_peak", spans)
    np.testing.assert_array_equal(after, _oracle(st, spans, "m:ins.tilt_peak"))
    assert not np.array_equal(before, after)


def test_a_chunk_deleted_or_cut_short_since_it_was_read_is_a_results_error(tmp_path):
    spans = [(0, 5), (5, 9)]
    st = _store(tmp_path, spans)
    st.column("in", "gyro.x_c", spans)
    path = st.path / "chunk-000000000005-000000000009.npz"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ResultsError, match="is damaged"):
        st.column("in", "gyro.x_c", spans)
    os.remove(path)
    with pytest.raises(ResultsError, match="is damaged"):
        st.column("in", "gyro.x_c", spans)
