"""The registries: every random stream is its documented SeedSequence key (drawn here from
numpy directly) and no two coincide; every engine column becomes a known metric."""

from __future__ import annotations

import numpy as np

from oscbudget.sampling import streams


def _direct(seed, key, shape=4):
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key)).random(shape)


def test_each_stream_is_its_documented_key():
    seed = 12345
    index = np.array([7, 2**62 + 3])  # a sample, and a Saltelli B row
    got = streams.inputs(seed, index, 4)
    vib = streams.random_vibration(seed, index, 2, (2, 3))
    nav = streams.navigation_noise(seed, index)
    for row, i in enumerate(index):
        assert np.array_equal(got[row], _direct(seed, (int(i),)))
        assert np.array_equal(vib[row], _direct(seed, (int(i), 1, 2), (2, 3)))
        assert np.array_equal(next(nav).standard_normal(5),
                              np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(int(i), 2))).standard_normal(5))
    assert np.array_equal(streams.pilot(seed).random(4), _direct(seed, (0, 3)))
    assert np.array_equal(streams.halves(seed).random(4), _direct(seed, (0, 4)))
    assert np.array_equal(streams.bootstrap(seed).random(4), _direct(seed, (0, 5)))


def test_no_two_streams_of_a_run_coincide():
    seed = 3
    index = np.arange(4)
    draws = list(streams.inputs(seed, index, 2))
    draws += [d for k in range(3) for d in streams.random_vibration(seed, index, k, (2,))]
    draws += [g.random(2).copy() for g in streams.navigation_noise(seed, index)]
    draws += list(streams.inputs(seed, streams.SALTELLI_B + index, 2))
    draws += [streams.pilot(seed).random(2), streams.sobol_scramble(seed).random(2), streams.halves(seed).random(2),
              streams.bootstrap(seed).random(2)]
    assert len({tuple(d) for d in draws}) == len(draws)


def test_every_engine_column_becomes_a_known_metric():
    from oscbudget.config.metrics import ENGINE_COLUMNS, METRICS, engine_metric_names

    for gyro, system in (("gyro.angle_error_peak", "ins"), ("gyro.rate_error_peak", "ins"),
                         ("conventional.drift_peak", "conventional")):
        names = engine_metric_names(gyro, system)
        assert len(names) == len(ENGINE_COLUMNS) and set(names) <= set(METRICS)


def test_a_message_names_a_saltelli_row_as_such():
    assert streams.sample_name(12) == "sample 12"
    assert streams.sample_name(streams.SALTELLI_B + 7) == "the Saltelli design's row 7 of B"
