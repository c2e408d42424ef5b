"""A numpy Generator's random numbers drawn inside compiled kernels, bit for bit.

The variation operators draw their random numbers one individual at a time (uniform doubles,
and bounded integers for the blocks a shorter child keeps). To run them for a whole
population in one compiled kernel while keeping every run bit-identical to the per-individual
operators, the kernel draws from the *raw words* of the solver's own PCG64 generator exactly as
numpy's :class:`numpy.random.Generator` would:

* a double is ``(w >> 11) * 2**-53`` of the next 64-bit word ``w`` (``Generator.random``);
* a 32-bit integer is the low half of the next word, the high half being kept for the next
  32-bit draw (PCG64's ``next_uint32`` buffer, which doubles leave untouched);
* a bounded integer in ``[0, n]`` is Lemire's multiply-and-reject on 32-bit draws
  (``random_bounded_uint64`` for ``n < 2**32``);
* ``choice(pop, size, replace=False)`` for a small population is Floyd's algorithm followed by
  a Fisher-Yates shuffle of the sample (numpy's branch for ``pop <= 10000``).

:meth:`RawWords.take` reads a budget of words ahead without keeping the generator advanced;
:meth:`RawWords.commit` then moves the generator exactly as far as the kernel read, buffer
included, so the generator ends where the per-individual draws would have left it. The
kernels keep their position in a small ``state`` array ``[next word, has_uint32, uinteger]``
and set ``state[3]`` when the budget ran out (the caller then takes a larger one).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "RawWords",
    "bounded_integer",
    "choice_without_replacement",
    "next_double",
    "next_uint32",
]

_POSITION, _HAS_UINT32, _UINTEGER, _OVERFLOW = 0, 1, 2, 3
_MASK32 = np.uint64(0xFFFFFFFF)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2**-53


@numba.njit(cache=True)
def _next_word(words: NDArray, state: NDArray) -> np.uint64:
    """The next raw 64-bit word (0 and the overflow flag when the budget is used up)."""
    position = state[_POSITION]
    if position >= words.size:
        state[_OVERFLOW] = 1
        return np.uint64(0)
    state[_POSITION] = position + 1
    return words[position]


@numba.njit(cache=True)
def next_double(words: NDArray, state: NDArray) -> float:
    """``Generator.random()``: a double in [0, 1) from the next word."""
    return float(_next_word(words, state) >> np.uint64(11)) * _TO_UNIT


@numba.njit(cache=True)
def next_uint32(words: NDArray, state: NDArray) -> np.uint64:
    """PCG64's buffered 32-bit draw (low half of a word now, its high half next time)."""
    if state[_HAS_UINT32]:
        state[_HAS_UINT32] = 0
        return np.uint64(state[_UINTEGER])
    word = _next_word(words, state)
    state[_HAS_UINT32] = 1
    state[_UINTEGER] = np.int64(word >> np.uint64(32))
    return word & _MASK32


@numba.njit(cache=True)
def bounded_integer(words: NDArray, state: NDArray, high: int) -> int:
    """A uniform integer in ``[0, high]`` (``high < 2**32 - 1``) by Lemire's rejection."""
    if high == 0:
        return np.int64(0)
    span = np.uint64(high + 1)
    m = next_uint32(words, state) * span
    leftover = m & _MASK32
    if leftover < span:
        threshold = (_MASK32 - np.uint64(high)) % span
        while leftover < threshold and not state[_OVERFLOW]:  # all-zero words past the end
            m = next_uint32(words, state) * span
            leftover = m & _MASK32
    return np.int64(m >> np.uint64(32))


@numba.njit(cache=True)
def choice_without_replacement(words: NDArray, state: NDArray, pop: int, size: int, out: NDArray):
    """``Generator.choice(pop, size, replace=False)`` into ``out[:size]`` (``pop <= 10000``)."""
    for t in range(size):
        j = pop - size + t
        value = bounded_integer(words, state, j)
        for q in range(t):
            if out[q] == value:
                value = j
                break
        out[t] = value
    for i in range(size - 1, 0, -1):
        j = bounded_integer(words, state, i)
        out[i], out[j] = out[j], out[i]


@dataclass
class RawWords:
    """Raw words read ahead from a Generator, and the state to move it by what was used.

    Attributes
    ----------
    words : ndarray of uint64
    state : ndarray of int64 (4,)
        The kernels' position: next word, has_uint32, uinteger, overflow flag.
    """

    rng: np.random.Generator
    start: dict[str, Any]
    words: NDArray[np.uint64]
    state: NDArray[np.int64]

    @classmethod
    def supports(cls, rng: np.random.Generator) -> bool:
        """Whether the generator's bits can be emulated (PCG64 only)."""
        return type(rng.bit_generator) is np.random.PCG64

    @classmethod
    def take(cls, rng: np.random.Generator, n_words: int) -> RawWords:
        """Read ``n_words`` words ahead; the generator is put back where it was."""
        bits = rng.bit_generator
        start = bits.state
        words = bits.random_raw(int(n_words))
        bits.state = start
        buffered = start["has_uint32"], start["uinteger"]
        state = np.array([0, buffered[0], buffered[1], 0], dtype=np.int64)
        return cls(rng, start, np.ascontiguousarray(words, dtype=np.uint64), state)

    @property
    def overflowed(self) -> bool:
        """Whether a kernel asked for more words than were taken."""
        return bool(self.state[_OVERFLOW])

    def commit(self) -> None:
        """Advance the generator by the words used and set its 32-bit buffer as the kernel
        left it: afterwards it is where numpy's own draws would have left it."""
        bits = self.rng.bit_generator
        bits.state = self.start
        bits.advance(int(self.state[_POSITION]))
        after = bits.state
        after["has_uint32"] = int(self.state[_HAS_UINT32])
        after["uinteger"] = int(self.state[_UINTEGER])
        bits.state = after
