"""The results folder type: what its readers rely on is checked on reading, and named."""

from __future__ import annotations

import json

import pytest

from oscbudget.errors import ResultsError
from oscbudget.results.folder import SUMMARY, ResultsFolder


def _summary(tmp_path, data):
    (tmp_path / SUMMARY).write_text(json.dumps(data) if not isinstance(data, str) else data)
    return ResultsFolder(tmp_path)


def test_a_summary_without_what_readers_need_is_named(tmp_path):
    folder = _summary(tmp_path, {"profile": {"name": "x"}, "seed": 0, "samples": 1, "model": "analytic"})
    with pytest.raises(ResultsError, match=r"KeyError: 'metrics, profile.sha256, profile.source'"):
        folder.summary()


def test_a_truncated_or_non_finite_summary_is_refused(tmp_path):
    with pytest.raises(ResultsError, match="not whole"):
        _summary(tmp_path, '{"profile": {"name": "x", "sha25').summary()
    with pytest.raises(ResultsError, match="non-finite"):
        _summary(tmp_path, '{"profile": {}, "x": NaN}').summary()


def test_no_results_is_said_so(tmp_path):
    with pytest.raises(ResultsError, match="holds no oscbudget results"):
        ResultsFolder(tmp_path).require()
    with pytest.raises(ResultsError, match="no summary.json"):
        ResultsFolder(tmp_path).summary()


def test_record_sets_one_entry_and_keeps_the_rest(tmp_path):
    data = {"profile": {"name": "x", "sha256": "0", "source": "p.yaml"}, "seed": 3, "samples": 1, "model": "ode",
            "metrics": {}, "budget": {"rows": [1, 2]}}
    folder = _summary(tmp_path, data)
    folder.record("gate", {"overall": "pass"})
    assert json.loads((tmp_path / SUMMARY).read_text()) == {**data, "gate": {"overall": "pass"}}


def test_a_failed_staging_leaves_the_folder_as_it_was(tmp_path):
    out = tmp_path / "res"
    with pytest.raises(RuntimeError), ResultsFolder(out).staged() as stage:
        (stage / SUMMARY).write_text("{}")
        raise RuntimeError("mid-write")
    assert not out.exists() and list(tmp_path.iterdir()) == []
