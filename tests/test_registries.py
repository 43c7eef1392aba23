"""The registries: every random stream is its documented SeedSequence key (drawn here from
numpy directly) and no two coincide; every engine column becomes a known metric."""

from __future__ import annotations

import numpy as np

from oscbudget import streams


def _direct(seed, key):
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key)).random(4)


def test_each_stream_is_its_documented_key():
    seed = 12345
    assert np.array_equal(streams.inputs(seed, 7).random(4), _direct(seed, (7,)))
    assert np.array_equal(streams.random_vibration(seed, 7, 2).random(4), _direct(seed, (7, 1, 2)))
    assert np.array_equal(streams.navigation_noise(seed, 7).random(4), _direct(seed, (7, 2)))
    assert np.array_equal(streams.pilot(seed).random(4), _direct(seed, (0, 3)))


def test_no_two_streams_of_a_run_coincide():
    seed = 3
    draws = [streams.inputs(seed, i).random(2) for i in range(4)]
    draws += [streams.random_vibration(seed, i, k).random(2) for i in range(4) for k in range(3)]
    draws += [streams.navigation_noise(seed, i).random(2) for i in range(4)]
    draws += [streams.pilot(seed).random(2), streams.sobol_scramble(seed).random(2)]
    assert len({tuple(d) for d in draws}) == len(draws)


def test_every_engine_column_becomes_a_known_metric():
    from oscbudget.metrics import ENGINE_COLUMNS, METRICS, engine_metric_names

    for gyro, system in (("gyro.angle_error_peak", "ins"), ("gyro.rate_error_peak", "ins"),
                         ("conventional.drift_peak", "conventional")):
        names = engine_metric_names(gyro, system)
        assert len(names) == len(ENGINE_COLUMNS) and set(names) <= set(METRICS)
