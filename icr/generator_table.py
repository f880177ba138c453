"""Per-face wrench generators of a fingertip surface, stored ragged.

A face's generators span every contact wrench of a fingertip centred on it
(:func:`icr.fingertip_field.feature_generator_table`): three or four per feature it touches, and a
face touches one to a dozen features (two on average on the YCB mug). Padding every face to the
widest made the table eight times its content (120 MB on the mug's certified surface), and each
split of faces copied it whole. Here each face owns a slice of the rows; splitting faces
re-indexes the slices and adds the new faces' rows as one more block, without copying the old
ones (concatenating them copied the whole table at each split: 28 copies of 0.4 to 0.7 million
rows, 1.6 s of the YCB mug's quick tolerance objective).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class Rows:
    """The rows of a generator table: a first block and the blocks appended after it, read as
    one array. Splits of faces append blocks (a few thousand rows each) to a first block of
    half a million: reading gathers from the first block and, where an index falls beyond it,
    from the later blocks joined once, on first read (a pass over every block per read cost
    2.3 s of the box's tolerance objective). Shared, never changed, by the tables that take
    faces from one another."""

    __slots__ = ("_tail", "blocks", "first", "n")

    def __init__(self, blocks):
        self.blocks = tuple(np.asarray(b, dtype=float).reshape(-1, 6) for b in blocks)
        self.first = len(self.blocks[0])
        self.n = sum(len(b) for b in self.blocks)
        self._tail = None

    def __len__(self) -> int:
        return self.n

    def appended(self, other: Rows) -> Rows:
        return Rows(self.blocks + other.blocks)

    def __getitem__(self, idx) -> np.ndarray:
        """The rows at integer indices of any shape, ``idx.shape + (6,)``."""
        idx = np.asarray(idx)
        head = self.blocks[0]
        if len(self.blocks) == 1:
            return head[idx]
        if self._tail is None:
            self._tail = np.concatenate(self.blocks[1:])
        if self.first == 0:
            return self._tail[idx]
        if idx.size == 0 or idx.max() < self.first:
            return head[idx]
        if idx.min() >= self.first:  # most reads: faces split after the first block
            return self._tail[idx - self.first]
        out = head[np.minimum(idx, self.first - 1)]
        later = np.nonzero(idx >= self.first)
        out[later] = self._tail[idx[later] - self.first]
        return out


@dataclass(frozen=True)
class GeneratorTable:
    """Wrench generators of ``n`` faces: face ``f`` owns rows ``start[f] : start[f] + count[f]``
    of :attr:`rows`.

    Attributes
    ----------
    rows : Rows, or an (m, 6) float array (made a Rows of one block)
    start, count : (n,) int
    """

    rows: Rows
    start: np.ndarray
    count: np.ndarray

    def __post_init__(self):
        if not isinstance(self.rows, Rows):
            object.__setattr__(self, "rows", Rows([self.rows]))
        if len(self.count) and int(self.count.min()) < 1:
            raise ValueError("every face of a generator table needs at least one generator")

    @property
    def blocks(self) -> tuple:
        """The row blocks, first to last."""
        return self.rows.blocks

    @property
    def n_rows(self) -> int:
        """Rows in all blocks (those no face owns any more included)."""
        return len(self.rows)

    def __len__(self) -> int:
        return len(self.count)

    @property
    def width(self) -> int:
        """The most generators of one face."""
        return int(self.count.max()) if len(self.count) else 0

    def padded(self, faces) -> np.ndarray:
        """The generators of ``faces`` as ``(k, w, 6)``, ``w`` the most among them, each face's
        list padded by repeating its last generator (the same hull)."""
        faces = np.asarray(faces, dtype=np.int64)
        c = self.count[faces]
        w = int(c.max()) if c.size else 0
        last = np.maximum(c - 1, 0)
        idx = self.start[faces][..., None] + np.minimum(np.arange(w), last[..., None])
        return self.rows[idx]

    def gathered(self, faces) -> tuple[np.ndarray, np.ndarray]:
        """The generators of ``faces`` one face after another, unpadded, ``(m, 6)``, and the row
        where each face's begin, ``(k,) int`` (for ``np.minimum.reduceat``; every face of a
        table owns at least one row)."""
        faces = np.asarray(faces, dtype=np.int64)
        c = self.count[faces]
        begin = np.zeros(len(c), dtype=np.int64)
        np.cumsum(c[:-1], out=begin[1:])
        idx = np.repeat(self.start[faces] - begin, c) + np.arange(int(c.sum()))
        return self.rows[idx], begin

    def face(self, f) -> np.ndarray:
        """The generators of one face, ``(count, 6)``."""
        return self.rows[np.arange(self.start[f], self.start[f] + self.count[f])]

    def take(self, faces) -> GeneratorTable:
        """The table of the given faces, in that order (rows shared, not copied)."""
        faces = np.asarray(faces, dtype=np.int64)
        return GeneratorTable(self.rows, self.start[faces], self.count[faces])

    def replaced(self, faces, other: GeneratorTable) -> GeneratorTable:
        """This table with the given faces' generators replaced by ``other``'s, in order."""
        faces = np.asarray(faces, dtype=np.int64)
        start, count = self.start.copy(), self.count.copy()
        start[faces] = other.start + self.n_rows
        count[faces] = other.count
        return GeneratorTable(self.rows.appended(other.rows), start, count)
