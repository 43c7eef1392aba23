"""The compiled seeding (oscbudget.engine.seeding) against numpy itself: PCG64's state after
SeedSequence(seed, spawn_key=key), its doubles, and the normals of a Generator set to that
state, bit for bit, over many seeds, indices and keys (single entries, the registry's
shapes, entries of one and two 32-bit words, the Saltelli rows' 2^62 + i)."""

from __future__ import annotations

import numpy as np
import pytest

from oscbudget.engine import seeding


def _numpy(seed, key):
    return np.random.PCG64(np.random.SeedSequence(seed, spawn_key=tuple(int(v) for v in key)))


def _keys(rng, n):
    """n keys of 1 to 3 entries: small, 32-bit edges, two-word and near 2^64 values."""
    pools = [list(range(10)), [2**31, 2**32 - 1, 2**32, 2**32 + 1], [2**62, 2**62 + 7, 2**63, 2**64 - 1],
             [int(v) for v in rng.integers(0, 2**63, 8, dtype=np.uint64)]]
    out = []
    for _ in range(n):
        m = int(rng.integers(1, 4))
        out.append(tuple((p := pools[int(rng.integers(0, 4))])[int(rng.integers(0, len(p)))] for _ in range(m)))
    return out


@pytest.mark.parametrize("seed", [0, 1, 7, 12345, 2**32 - 1, 2**32, 2**40 + 3, 2**63 - 1])
def test_the_states_are_numpys(seed):
    rng = np.random.default_rng(seed % 1000)
    for key in _keys(rng, 150):
        st = seeding.states(seed, np.array([[np.uint64(v) for v in key]], dtype=np.uint64))[0]
        want = _numpy(seed, key).state["state"]
        assert (int(st[0]) << 64 | int(st[1]), int(st[2]) << 64 | int(st[3])) == (want["state"], want["inc"]), key


def test_a_blocks_doubles_are_numpys_row_by_row():
    # 3,000 consecutive sample indices and the Saltelli rows' (2^62 + i), 2 x 3 x 5 doubles each
    index = np.concatenate([np.arange(3000), 2**62 + np.arange(50)]).astype(np.uint64)
    for rest in ((), (1, 4), (2,)):
        keys = np.column_stack([index, *(np.full(index.size, r, dtype=np.uint64) for r in rest)])
        got = seeding.doubles(99, keys, (2, 3, 5))
        for row in (0, 1, 2, 1234, 2999, 3000, 3049):
            key = tuple(int(v) for v in keys[row])
            want = np.random.default_rng(np.random.SeedSequence(99, spawn_key=key)).random((2, 3, 5))
            assert np.array_equal(got[row], want), key
        sample = np.random.default_rng(0).integers(0, index.size, 200)
        for row in sample:
            key = tuple(int(v) for v in keys[row])
            assert np.array_equal(got[row], np.random.default_rng(np.random.SeedSequence(99, spawn_key=key))
                                  .random((2, 3, 5))), key


def test_a_generator_at_a_seeded_state_draws_numpys_normals():
    keys = np.array([[i, 2] for i in (0, 1, 17, 2**62 + 5)], dtype=np.uint64)
    for g, key in zip(seeding.generators(seeding.states(4, keys)), keys, strict=True):
        want = np.random.default_rng(np.random.SeedSequence(4, spawn_key=tuple(int(v) for v in key)))
        assert np.array_equal(g.standard_normal(1000), want.standard_normal(1000))
        assert np.array_equal(g.uniform(-0.5, 0.5, 10), want.uniform(-0.5, 0.5, 10))


def test_a_negative_seed_is_refused():
    with pytest.raises(ValueError, match="non-negative"):
        seeding.states(-1, np.zeros((1, 1), dtype=np.uint64))
