"""Possible sets of a whole pass, one compressed bit plane per sample.

The smoother of section 4.2 needs the possible set ``X(t_k)`` of every sample from both
passes (the complete possible set is ``X_f(t_k) ∩ X_b(t_k)``), and the run record keeps
them for ``escape`` and ``audit``. Stored as ``np.packbits`` planes they take ``K N / 8``
bytes a pass for K samples of N cells: 0.44 GB a pass for the 720 samples of the Bay
of Biscay at 250 m, 2.7 GB at 100 m. A possible set is blocky (the sea ahead of a
barrier, a few fronts), so each packed plane is stored on its own in tiles of
``TILE_ROWS`` rows by ``TILE_BYTES`` bytes (64 x 64 cells): a tile with no bit set or
every bit set is one byte of class, only the others (the tiles a front or a coast
crosses) keep their bytes, and the classes and those bytes are zlib-compressed at level
1. zlib alone had to read the whole plane (15 ms for the 8 MB of a 8192² grid, about as
much as the observer's step there); the tiles' classes cost one pass of comparisons. A
plane is decoded on demand, bit for bit the plane that was stored, so every reader sees
exactly what ``np.packbits`` gave. Planes stored as one zlib stream of the whole plane
(run records of format ``securezone-run/2``) read alike.

:class:`PackedPlanes` behaves like the ``(K, ny, ceil(nx / 8))`` uint8 array it
replaces for the readers (``planes[k]``, ``len``, iteration, ``np.asarray``), so code
written for the array, and runs stored with it (``run.npz`` before issue 13), read alike.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterator

import numba as nb
import numpy as np

#: zlib level of the planes: level 1 compresses blocky planes nearly as well as level 6
#: at a fraction of the time (docs/observer.md)
ZLIB_LEVEL = 1

#: a tiled plane's first byte (a zlib stream starts with 0x78, or 0x08-0xf8 in steps of
#: 16 for other windows: never 0x54)
TILED = 0x54
#: rows and bytes (8 cells a byte) of the tiles a plane is classified in
TILE_ROWS = 64
TILE_BYTES = 8
#: tile classes: no bit set, every cell's bit set, the tile's bytes stored
EMPTY, FULL, STORED = 0, 1, 2


def _full_words(nx: int) -> np.ndarray:
    """``(ntx,)`` uint64: each tile column's row of 8 bytes with every cell set, as
    ``np.packbits`` writes it (the row's last byte padded with zeros, no bytes beyond)."""
    rb = (nx + 7) // 8
    full = np.zeros(-(-rb // TILE_BYTES) * TILE_BYTES, np.uint8)
    full[:rb] = 0xFF
    if nx % 8:
        full[rb - 1] = (0xFF << (8 - nx % 8)) & 0xFF
    return full.view(np.uint64)


@nb.njit(cache=True)
def _encode(words, full, classes, body):
    """Classify each tile of a packed plane into ``classes``; copy the STORED tiles' rows
    into ``body`` (row by row within a tile, tiles in row-major order); returns the words
    written. ``words`` ``(ny, ntx)`` uint64 is the plane with its rows padded to whole
    tiles: one word is one tile's row."""
    ny, ntx = words.shape
    nty = classes.shape[0]
    n = 0
    for ti in range(nty):
        i0 = ti * TILE_ROWS
        i1 = min(i0 + TILE_ROWS, ny)
        for tj in range(ntx):
            f = full[tj]
            zero = True
            every = True
            for i in range(i0, i1):
                w = words[i, tj]
                zero &= w == 0
                every &= w == f
            if zero:
                classes[ti, tj] = EMPTY
            elif every:
                classes[ti, tj] = FULL
            else:
                classes[ti, tj] = STORED
                for i in range(i0, i1):
                    body[n] = words[i, tj]
                    n += 1
    return n


@nb.njit(cache=True)
def _decode(classes, body, full, words):
    """Inverse of :func:`_encode` into ``words`` ``(ny, ntx)``; returns the words of
    ``body`` read, or -1 for a body too short or an unknown class (the caller also checks
    that the whole body was read)."""
    ny, ntx = words.shape
    nty = classes.shape[0]
    n = 0
    for ti in range(nty):
        i0 = ti * TILE_ROWS
        i1 = min(i0 + TILE_ROWS, ny)
        for tj in range(ntx):
            c = classes[ti, tj]
            if c == STORED:
                if n + (i1 - i0) > body.shape[0]:
                    return -1
                for i in range(i0, i1):
                    words[i, tj] = body[n]
                    n += 1
            elif c == EMPTY or c == FULL:
                w = full[tj] if c == FULL else np.uint64(0)
                for i in range(i0, i1):
                    words[i, tj] = w
            else:
                return -1
    return n


class PackedPlanes:
    """K bit planes of ``ny x nx`` cells, each packed along rows and zlib-compressed.

    Parameters
    ----------
    count
        Number of planes (samples) K.
    ny, nx
        Grid shape of one plane.
    level
        zlib compression level (1 fastest, 9 smallest).

    Notes
    -----
    ``planes[k]`` returns a fresh ``(ny, ceil(nx / 8))`` uint8 array equal to
    ``np.packbits(mask, axis=1)`` of the mask that was stored; ``planes[k] = packed`` (or
    :meth:`store_mask`) stores one. Planes may be written in any order (the backward
    pass visits the samples from the last); reading a plane never written raises.
    """

    def __init__(self, count: int, ny: int, nx: int, *, level: int = ZLIB_LEVEL):
        self.ny, self.nx = int(ny), int(nx)
        self.row_bytes = (self.nx + 7) // 8
        self.level = int(level)
        self._chunks: list[bytes | np.ndarray | None] = [None] * int(count)

    # ------------------------------------------------------------ array-like reading
    @property
    def shape(self) -> tuple[int, int, int]:
        """``(K, ny, ceil(nx / 8))``, the shape of the packed array these planes stand for."""
        return (len(self._chunks), self.ny, self.row_bytes)

    @property
    def dtype(self) -> np.dtype:
        return np.dtype(np.uint8)

    def __len__(self) -> int:
        return len(self._chunks)

    def _index(self, k) -> int:
        if not isinstance(k, (int, np.integer)):
            raise TypeError(f"PackedPlanes index must be an integer sample index, not {type(k).__name__}")
        n = len(self._chunks)
        k = int(k)
        if k < 0:
            k += n
        if not 0 <= k < n:
            raise IndexError(f"sample {k} out of range (0..{n - 1})")
        return k

    def __getitem__(self, k) -> np.ndarray:
        k = self._index(k)
        chunk = self._chunks[k]
        if chunk is None:
            raise ValueError(f"possible set of sample {k} was never stored")
        if chunk[0] != TILED:  # one zlib stream of the whole plane (format /2)
            raw = zlib.decompress(chunk)
            return np.frombuffer(raw, np.uint8).reshape(self.ny, self.row_bytes).copy()
        raw = np.frombuffer(zlib.decompress(chunk[1:]), np.uint8)
        nty, ntx = self._tiles
        head = 8 + nty * ntx
        fits = len(raw) >= head and tuple(raw[:8].view("<u4")) == (self.ny, self.nx) \
            and (len(raw) - head) % 8 == 0
        words = np.empty((self.ny, ntx), np.uint64)
        if not fits or _decode(raw[8:head].reshape(nty, ntx), raw[head:].view(np.uint64),
                               _full_words(self.nx), words) != (len(raw) - head) // 8:
            raise ValueError(f"possible set of sample {k} does not fit a {self.ny} x {self.nx} grid")
        out = words.view(np.uint8)
        return out if out.shape[1] == self.row_bytes else out[:, : self.row_bytes].copy()

    @property
    def _tiles(self) -> tuple[int, int]:
        return (-(-self.ny // TILE_ROWS), -(-self.row_bytes // TILE_BYTES))

    def __iter__(self) -> Iterator[np.ndarray]:
        for k in range(len(self._chunks)):
            yield self[k]

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        out = np.empty(self.shape, np.uint8)
        for k in range(len(self._chunks)):
            out[k] = self[k]
        return out if dtype is None else out.astype(dtype)

    def mask(self, k: int) -> np.ndarray:
        """The stored set at sample ``k`` as a ``(ny, nx)`` bool grid."""
        return np.unpackbits(self[k], axis=-1, count=self.nx).astype(bool)

    def nonempty(self) -> np.ndarray:
        """``(K,)`` bools: whether each stored plane holds at least one cell."""
        return np.array([bool(self[k].any()) for k in range(len(self._chunks))], dtype=bool)

    @property
    def nbytes(self) -> int:
        """Bytes held in memory (the compressed planes)."""
        return int(sum(len(c) for c in self._chunks if c is not None))

    @property
    def raw_nbytes(self) -> int:
        """Bytes the same planes take packed but uncompressed (``K ny ceil(nx / 8)``)."""
        return len(self._chunks) * self.ny * self.row_bytes

    # ------------------------------------------------------------ writing
    def __setitem__(self, k, packed: np.ndarray) -> None:
        k = self._index(k)
        packed = np.ascontiguousarray(packed, dtype=np.uint8)
        if packed.shape != (self.ny, self.row_bytes):
            raise ValueError(f"packed plane of shape {packed.shape}, expected {(self.ny, self.row_bytes)}")
        nty, ntx = self._tiles
        if ntx * TILE_BYTES == self.row_bytes:
            words = packed.view(np.uint64)
        else:  # rows padded with zeros to whole tiles
            pad = np.zeros((self.ny, ntx * TILE_BYTES), np.uint8)
            pad[:, : self.row_bytes] = packed
            words = pad.view(np.uint64)
        classes = np.empty((nty, ntx), np.uint8)
        body = np.empty(words.size, np.uint64)
        n = _encode(words, _full_words(self.nx), classes, body)
        shape = np.array([self.ny, self.nx], "<u4").tobytes()  # read back as a check
        self._chunks[k] = bytes((TILED,)) + zlib.compress(shape + classes.tobytes() + body[:n].tobytes(),
                                                          self.level)

    def store_mask(self, k: int, mask: np.ndarray) -> None:
        """Pack (``np.packbits`` along rows) and store the ``(ny, nx)`` bool mask of sample ``k``."""
        self[k] = np.packbits(mask, axis=1)

    # ------------------------------------------------------------ conversions
    @classmethod
    def from_packed(cls, packed: np.ndarray, nx: int, *, level: int = ZLIB_LEVEL) -> PackedPlanes:
        """Compress a ``(K, ny, ceil(nx / 8))`` packed array (a run stored before issue 13)."""
        packed = np.asarray(packed, dtype=np.uint8)
        if packed.ndim != 3 or packed.shape[2] != (nx + 7) // 8:
            raise ValueError(f"packed planes of shape {packed.shape} do not fit a width of {nx} cells")
        out = cls(packed.shape[0], packed.shape[1], nx, level=level)
        for k in range(packed.shape[0]):
            out[k] = packed[k]
        return out

    def to_buffers(self) -> tuple[np.ndarray, np.ndarray]:
        """``(data, offsets)``: the compressed planes end to end (uint8) and the (K + 1,)
        int64 offsets of each plane in ``data`` (what ``run.npz`` stores)."""
        if any(c is None for c in self._chunks):
            raise ValueError("cannot store planes: some samples' possible sets were never stored")
        sizes = np.array([len(c) for c in self._chunks], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        data = np.empty(int(offsets[-1]), np.uint8)
        for k, c in enumerate(self._chunks):
            data[offsets[k]:offsets[k + 1]] = np.frombuffer(c, np.uint8)
        return data, offsets

    @classmethod
    def from_buffers(cls, data: np.ndarray, offsets: np.ndarray, ny: int, nx: int) -> PackedPlanes:
        """Inverse of :meth:`to_buffers` (no copy: each plane is a view of ``data``)."""
        data = np.ascontiguousarray(data, dtype=np.uint8)
        offsets = np.asarray(offsets, dtype=np.int64)
        if offsets.ndim != 1 or len(offsets) < 1 or offsets[0] != 0 or offsets[-1] != len(data) \
                or np.any(np.diff(offsets) < 0):
            raise ValueError("plane offsets do not describe the data buffer")
        out = cls(len(offsets) - 1, ny, nx)
        # numpy views (not memoryviews): the planes still pickle (dask workers, copies)
        out._chunks = [data[offsets[k]:offsets[k + 1]] for k in range(len(offsets) - 1)]
        return out

