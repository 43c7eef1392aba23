"""The compiled kernels over threads: a sample's numbers do not depend on the range of
samples it is computed in (nothing of one sample carries into the next)."""

from __future__ import annotations

from pathlib import Path

import numba
import numpy as np
import pytest

import oscbudget.engine.analytic
import oscbudget.engine.ode
import oscbudget.engine.platform
from oscbudget.config import load_profile
from oscbudget.montecarlo.run import simulate, with_overrides
from oscbudget.sampling import draw

ROOT = Path(__file__).resolve().parents[2]


def one_range_per_sample(kernel, n, *args):
    for i in range(n):
        kernel(i, i + 1, *args)


@pytest.mark.parametrize(("name", "model"), [("fighter-climb.yaml", "analytic"), ("og2-rate.yaml", "ode"),
                                             ("transport-aided.yaml", "analytic")])
def test_a_sample_is_the_same_alone_or_after_others(monkeypatch, name, model):
    # all 6 samples in one range on one thread, against each sample in a range of its own:
    # bit for bit (the analytic and ODE tiers, and for transport-aided the navigation pass)
    prof = with_overrides(load_profile(ROOT / "profiles" / name), model=model)
    s = draw(prof, 0, 6)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        together = simulate(prof, s).metrics
    finally:
        numba.set_num_threads(threads)
    for module in (oscbudget.engine.analytic, oscbudget.engine.ode, oscbudget.engine.platform):
        monkeypatch.setattr(module, "over_threads", one_range_per_sample)
    alone = simulate(prof, s).metrics
    assert together.keys() == alone.keys()
    for k in together:
        assert np.array_equal(together[k], alone[k]), k
