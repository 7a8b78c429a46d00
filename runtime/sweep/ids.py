"""A compact set of run ids (16 hex digits = 64 bits each): 8 bytes per id, not ~100.

The resume of a CSV table and the de-duplication of random draws keep one entry per row or
draw; as Python strings in a set that is about 100 bytes each (1 GB for 1e7 runs), as sorted
uint64 in a numpy array it is 8 (80 MB). New ids go to a small Python set that is merged into
the sorted array when it grows past `buffer` entries.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray


def id_int(run_id: str) -> int:
    """A run id (16 hex digits) as an integer.

    Parameters
    ----------
    run_id : str
        A run id (`prm_sync.sweep.runs.run_id`).

    Returns
    -------
    int

    Raises
    ------
    ValueError
        For anything that is not 16 hex digits.

    Examples
    --------
    >>> from prm_sync.sweep.ids import id_int
    >>> id_int("00000000000000ff")
    255
    """
    if len(run_id) != 16:
        raise ValueError(f"not a run id: {run_id!r}")
    return int(run_id, 16)


class IdSet:
    """A set of 64-bit integers (run ids as `id_int`, or digests) with vectorized lookup.

    Parameters
    ----------
    values : iterable of int, optional
        Initial members.
    buffer : int, optional
        New members are kept in a Python set until there are this many, then merged into
        the sorted array.

    Examples
    --------
    >>> from prm_sync.sweep.ids import IdSet
    >>> s = IdSet([3, 1])
    >>> s.add(2)
    >>> len(s), 2 in s, 5 in s, s.contains_many([1, 5]).tolist()
    (3, True, False, [True, False])
    """

    def __init__(self, values: Iterable[int] = (), buffer: int = 1 << 16) -> None:
        self._sorted = np.zeros(0, dtype=np.uint64)
        self._recent: set[int] = set()
        self._buffer = buffer
        self.update(values)

    def __len__(self) -> int:
        return self._sorted.size + len(self._recent)

    def _merge(self) -> None:
        if self._recent:
            new = np.fromiter(self._recent, dtype=np.uint64, count=len(self._recent))
            self._sorted = np.union1d(self._sorted, new)
            self._recent = set()

    def add(self, value: int) -> None:
        """Add one value.

        Parameters
        ----------
        value : int
            A 64-bit unsigned integer.

        Examples
        --------
        >>> from prm_sync.sweep.ids import IdSet
        >>> s = IdSet()
        >>> s.add(7); s.add(7)
        >>> len(s)
        1
        """
        if value not in self:
            self._recent.add(value)
            if len(self._recent) >= self._buffer:
                self._merge()

    def update(self, values: Iterable[int]) -> None:
        """Add every value of an iterable.

        Parameters
        ----------
        values : iterable of int

        Examples
        --------
        >>> from prm_sync.sweep.ids import IdSet
        >>> s = IdSet()
        >>> s.update([1, 2, 2])
        >>> len(s)
        2
        """
        for v in values:
            self.add(v)

    def add_array(self, values: np.ndarray) -> None:
        """Add many at once.

        Parameters
        ----------
        values : ndarray of uint64

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync.sweep.ids import IdSet
        >>> s = IdSet()
        >>> s.add_array(np.array([5, 6], dtype=np.uint64))
        >>> 6 in s
        True
        """
        self._merge()
        self._sorted = np.union1d(self._sorted, np.asarray(values, dtype=np.uint64))

    def __contains__(self, value: object) -> bool:
        if not isinstance(value, int):
            return False
        if value in self._recent:
            return True
        a = self._sorted
        if not a.size:
            return False
        i = int(np.searchsorted(a, np.uint64(value)))
        return i < a.size and int(a[i]) == value

    def contains_many(self, values: list[int]) -> np.ndarray:
        """Which of the values are in the set.

        Parameters
        ----------
        values : list of int

        Returns
        -------
        ndarray of bool, shape (len(values),)

        Examples
        --------
        >>> from prm_sync.sweep.ids import IdSet
        >>> IdSet([1, 2]).contains_many([2, 3]).tolist()
        [True, False]
        """
        v = np.array(values, dtype=np.uint64)
        a = self._sorted
        out: NDArray[np.bool_]
        if a.size:
            i = np.minimum(np.searchsorted(a, v), a.size - 1)
            out = a[i] == v
        else:
            out = np.zeros(v.size, dtype=bool)
        if self._recent:
            out |= np.fromiter((x in self._recent for x in values), dtype=bool, count=v.size)
        return out
