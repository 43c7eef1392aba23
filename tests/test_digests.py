"""The same profile and seed give the same bits: every example profile's samples.parquet,
summary.json numbers and traces.npz, and every message of the bad-input corpus, against
digests stored before the layout was redrawn (tests/digest.py made them; rerun it only for a
change that is meant to change a number, and say so in the commit)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import digest  # noqa: E402

STORED = json.loads((Path(__file__).resolve().parent / "data" / "digests.json").read_text())


def test_every_example_profile_is_pinned():
    assert sorted(STORED["runs"]) == [p.name for p in digest.PROFILES]


@pytest.mark.slow
@pytest.mark.parametrize("profile", digest.PROFILES, ids=lambda p: p.stem)
def test_a_profile_gives_the_bits_it_gave(profile):
    assert digest.digest(profile) == STORED["runs"][profile.name]


def test_the_bad_input_corpus_gives_the_messages_it_gave():
    now = digest.bad_messages()
    assert sorted(now) == sorted(STORED["bad"])
    for name, messages in STORED["bad"].items():
        assert now[name] == messages, name
