"""numpy's per-sample streams, seeded in compiled code: SeedSequence(seed, spawn_key=KEY)
hashed into a PCG64 state, and PCG64's doubles, bit for bit what numpy gives, for a block
of samples at once.

A stream seeded in Python costs 9 - 40 us (SeedSequence, its generate_state, PCG64's
construction): for a sample of a fast tier that is most of its cost, and on many cores it
would be the bound. Here each is a few hundred nanoseconds. The algorithms are numpy's,
written again from their published definitions (O'Neill's PCG64 XSL-RR 128/64 with its
default multiplier; SeedSequence's hashmix and mix of the entropy pool, numpy's
bit_generator); tests/pipeline/test_seeding.py holds them to numpy's own over many seeds, indices
and keys.

    SeedSequence(seed, spawn_key=key): entropy = seed's 32-bit words, padded with zeros to
        the pool's 4, then the key's entries' words; the pool is mixed from it
        (mix_entropy); generate_state(4, uint64) hashes the pool into 8 words, read as 4
        little-endian 64-bit ones s0..s3.
    PCG64: initstate = s0 << 64 | s1, initseq = s2 << 64 | s3; state = 0, inc = initseq << 1 | 1,
        step, state += initstate, step. A draw steps, state = state * M + inc mod 2^128, and
        outputs rotr64(hi ^ lo, hi >> 58); a double is (draw >> 11) / 2^53.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numba import njit

_U32 = np.uint64(0xFFFFFFFF)
_INIT_A, _MULT_A = np.uint64(0x43B0D7E5), np.uint64(0x931E8875)
_INIT_B, _MULT_B = np.uint64(0x8B51F9DD), np.uint64(0x58F38DED)
_MIX_L, _MIX_R = np.uint64(0xCA01F9DD), np.uint64(0x4973F715)
_SHIFT16, _SHIFT32 = np.uint64(16), np.uint64(32)
_POOL = 4
#: PCG64's default multiplier, 0x2360ED051FC65DA4_4385DF649FCCF645, as its high and low words
_M_HI, _M_LO = np.uint64(0x2360ED051FC65DA4), np.uint64(0x4385DF649FCCF645)
#: the words a key entry may take: entries below 2^64
MAX_KEY_WORDS = 2


@njit(cache=True, nogil=True)
def _hashmix(value: np.uint64, const: np.ndarray) -> np.uint64:
    """SeedSequence's hashmix on 32-bit words (held in uint64, masked); const[0] advances."""
    value = (value ^ const[0]) & _U32
    const[0] = (const[0] * _MULT_A) & _U32
    value = (value * const[0]) & _U32
    return value ^ (value >> _SHIFT16)


@njit(cache=True, nogil=True)
def _mix(x: np.uint64, y: np.uint64) -> np.uint64:
    r = (_MIX_L * x - _MIX_R * y) & _U32
    return r ^ (r >> _SHIFT16)


@njit(cache=True, nogil=True)
def _words(n: np.uint64, out: np.ndarray, at: int) -> int:
    """n's 32-bit words, least first ([0] for 0), into out from at; the next free place."""
    out[at] = n & _U32
    at += 1
    n = n >> _SHIFT32
    while n > np.uint64(0):
        out[at] = n & _U32
        at += 1
        n = n >> _SHIFT32
    return at


@njit(cache=True, nogil=True)
def _mul128(ah: np.uint64, al: np.uint64, bh: np.uint64, bl: np.uint64) -> tuple[np.uint64, np.uint64]:
    """(ah:al) * (bh:bl) mod 2^128, as high and low words."""
    a0, a1 = al & _U32, al >> _SHIFT32
    b0, b1 = bl & _U32, bl >> _SHIFT32
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> _SHIFT32) + (p01 & _U32) + (p10 & _U32)
    lo = (p00 & _U32) | (mid << _SHIFT32)
    hi = p11 + (p01 >> _SHIFT32) + (p10 >> _SHIFT32) + (mid >> _SHIFT32)
    return hi + ah * bl + al * bh, lo


@njit(cache=True, nogil=True)
def _add128(ah: np.uint64, al: np.uint64, bh: np.uint64, bl: np.uint64) -> tuple[np.uint64, np.uint64]:
    lo = al + bl
    return ah + bh + (np.uint64(1) if lo < al else np.uint64(0)), lo


@njit(cache=True, nogil=True)
def _state(seed_words: np.ndarray, key: np.ndarray, entropy: np.ndarray) -> tuple[np.uint64, np.uint64,
                                                                                    np.uint64, np.uint64]:
    """PCG64's (state, inc) after seeding by SeedSequence(seed, spawn_key=key), as four words
    (state hi, lo, inc hi, lo); entropy is scratch of at least 4 + MAX_KEY_WORDS len(key)."""
    n = 0
    for w in seed_words:
        entropy[n] = w
        n += 1
    while n < _POOL:  # a spawn key follows: the seed's words are padded to the pool's size
        entropy[n] = 0
        n += 1
    for v in key:
        n = _words(v, entropy, n)
    const = np.empty(1, dtype=np.uint64)
    const[0] = _INIT_A
    pool = np.empty(_POOL, dtype=np.uint64)
    for i in range(_POOL):
        pool[i] = _hashmix(entropy[i] if i < n else np.uint64(0), const)
    for s in range(_POOL):
        for d in range(_POOL):
            if s != d:
                pool[d] = _mix(pool[d], _hashmix(pool[s], const))
    for s in range(_POOL, n):
        for d in range(_POOL):
            pool[d] = _mix(pool[d], _hashmix(entropy[s], const))
    h = _INIT_B
    w = np.empty(8, dtype=np.uint64)
    for i in range(8):
        v = (pool[i % _POOL] ^ h) & _U32
        h = (h * _MULT_B) & _U32
        v = (v * h) & _U32
        w[i] = v ^ (v >> _SHIFT16)
    s_hi, s_lo = w[0] | (w[1] << _SHIFT32), w[2] | (w[3] << _SHIFT32)
    q_hi, q_lo = w[4] | (w[5] << _SHIFT32), w[6] | (w[7] << _SHIFT32)
    inc_hi = (q_hi << np.uint64(1)) | (q_lo >> np.uint64(63))
    inc_lo = (q_lo << np.uint64(1)) | np.uint64(1)
    st_hi, st_lo = inc_hi, inc_lo  # 0 * M + inc
    st_hi, st_lo = _add128(st_hi, st_lo, s_hi, s_lo)
    m_hi, m_lo = _mul128(st_hi, st_lo, _M_HI, _M_LO)
    st_hi, st_lo = _add128(m_hi, m_lo, inc_hi, inc_lo)
    return st_hi, st_lo, inc_hi, inc_lo


@njit(cache=True, nogil=True)
def _doubles(st: np.ndarray, out: np.ndarray) -> None:
    """PCG64's next out.size doubles (out 1-D) from the state st (hi, lo, inc hi, lo), which advances."""
    hi, lo, ih, il = st[0], st[1], st[2], st[3]
    for j in range(out.size):
        m_hi, m_lo = _mul128(hi, lo, _M_HI, _M_LO)
        hi, lo = _add128(m_hi, m_lo, ih, il)
        x = hi ^ lo
        r = hi >> np.uint64(58)
        x = (x >> r) | (x << ((np.uint64(64) - r) & np.uint64(63)))
        out[j] = np.float64(x >> np.uint64(11)) * (1.0 / 9007199254740992.0)
    st[0], st[1] = hi, lo


@njit(cache=True, nogil=True)
def _block_states(seed_words: np.ndarray, keys: np.ndarray) -> np.ndarray:
    entropy = np.empty(_POOL + seed_words.size + MAX_KEY_WORDS * keys.shape[1], dtype=np.uint64)
    out = np.empty((keys.shape[0], 4), dtype=np.uint64)
    for r in range(keys.shape[0]):
        out[r, 0], out[r, 1], out[r, 2], out[r, 3] = _state(seed_words, keys[r], entropy)
    return out


@njit(cache=True, nogil=True)
def _block_doubles(states: np.ndarray, out: np.ndarray) -> None:
    for r in range(states.shape[0]):
        _doubles(states[r], out[r])


def _seed_words(seed: int) -> np.ndarray:
    if seed < 0:
        raise ValueError("a seed is a non-negative integer")
    words = [seed & 0xFFFFFFFF]
    seed >>= 32
    while seed:
        words.append(seed & 0xFFFFFFFF)
        seed >>= 32
    return np.array(words, dtype=np.uint64)


def states(seed: int, keys: np.ndarray) -> np.ndarray:
    """PCG64's state after np.random.default_rng(SeedSequence(seed, spawn_key=key)) for each
    row of keys, as (state high, state low, increment high, increment low) words.

    Parameters
    ----------
    seed : int
        The run's seed.
    keys : numpy.ndarray
        (n, m) spawn keys of m entries below 2^64 (uint64) [-].

    Returns
    -------
    numpy.ndarray
        (n, 4) uint64 [-].
    """
    keys = np.ascontiguousarray(keys, dtype=np.uint64)
    return _block_states(_seed_words(int(seed)), keys)


def doubles(seed: int, keys: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """What np.random.default_rng(SeedSequence(seed, spawn_key=key)).random(shape) gives,
    for each row of keys: the uniform doubles in [0, 1) of a fresh stream per row.

    Parameters
    ----------
    seed : int
        The run's seed.
    keys : numpy.ndarray
        (n, m) spawn keys (states) [-].
    shape : tuple of int
        Each row's draw.

    Returns
    -------
    numpy.ndarray
        (n, *shape) [-].
    """
    st = states(seed, keys)
    out = np.empty((st.shape[0], *shape))
    _block_doubles(st, out.reshape(st.shape[0], -1))
    return out


def generators(states: np.ndarray) -> Iterator[np.random.Generator]:
    """A numpy Generator on PCG64 at each row of states in turn: its draws of any kind
    (normals, integers) are those of the stream the row was seeded as, with no SeedSequence
    made. One Generator is set to each state in turn, so each is valid until the next is
    asked for.

    Parameters
    ----------
    states : numpy.ndarray
        (n, 4) uint64, as states gives [-].

    Yields
    ------
    numpy.random.Generator
    """
    bg = np.random.PCG64(0)
    g = np.random.Generator(bg)
    for st in states:
        bg.state = {"bit_generator": "PCG64", "has_uint32": 0, "uinteger": 0,
                    "state": {"state": int(st[0]) << 64 | int(st[1]), "inc": int(st[2]) << 64 | int(st[3])}}
        yield g
