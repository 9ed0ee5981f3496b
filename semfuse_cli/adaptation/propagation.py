"""Map propagation: what the cameras saw of a place labels the LiDAR points there later.

The cameras see a narrow part of each scan; the LiDAR sees all around. Over a flight,
though, most places pass through a camera's view at some time. Every pseudo-label
(:mod:`.pseudo_labels`, in the camera's view) is a vote for its voxel (``voxel_size``,
0.25 m as the annotated maps, in the run's map frame). A point of any scan of the same run
that is *out of* the cameras' view then takes its voxel's label when the votes are

* many enough: at least ``min_votes``;
* pure enough: the most voted class has at least ``min_purity`` of them;
* and in time: votes for a static class count whenever they were cast; votes for a dynamic
  class (person, bicycle, car, truck: ``mapping.dynamic_classes``) only within
  ``dynamic_window_ns`` of the scan (0.3 s by default: a walking person moves ~0.4 m, two
  voxels, in that time, so a vote older than that no longer marks where they are).

The map also **cleans the dynamic pseudo-labels**: a pseudo-label of a dynamic class in a
voxel with at least ``static_veto_votes`` static votes is dropped, as vote and as label
(:meth:`VoxelVotes.vetoed`). A person's or a car's body fills its voxels only while it is
there; a voxel that the cameras see as road or sidewalk at other times is the ground under
it, which a detection's foreground cluster reaches. On a simulated training flight this
drops 29 % of the person pseudo-labels, nearly all of them sidewalk, and keeps 99.9 % of
the right ones (person precision 52 -> 73 %, docs/adaptation.md).

Propagation needs the clouds in one map frame: a run without odometry (clouds in the
sensor frame) gets no propagated labels.

Example::

    votes = VoxelVotes(PropagationConfig(), num_classes=15)
    for cloud, labels in fov_pseudo_labels:
        votes.add(cloud.xyz, labels, stamp_ns)
    votes.freeze()
    more = votes.propagate(cloud.xyz, stamp_ns, ~cloud.in_fov)  # 255 where none
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import I32, I64, U8, Bool, Floats
from semfuse_cli.adaptation.errors import AdaptationError
from semfuse_cli.adaptation.pseudo_labels import IGNORE
from semfuse_cli.mapping._keys import pack, voxel_indices_within

DYNAMIC_CLASSES = (9, 10, 11, 12)  # person, bicycle, car, truck (mapping.dynamic_classes)


@dataclass(frozen=True, slots=True)
class PropagationConfig:
    """How votes become labels (module doc)."""

    voxel_size: float = 0.25
    min_votes: int = 2
    min_purity: float = 0.8
    dynamic_window_ns: int = 300_000_000
    dynamic_classes: tuple[int, ...] = DYNAMIC_CLASSES
    static_veto_votes: int = 2

    def __post_init__(self) -> None:
        if not self.voxel_size > 0:
            raise AdaptationError(f"propagation voxel size must be > 0, got {self.voxel_size}.")
        if self.min_votes < 1 or not 0.5 <= self.min_purity <= 1.0:
            raise AdaptationError(
                "propagation needs min_votes >= 1 and min_purity in [0.5, 1], got "
                f"{self.min_votes} and {self.min_purity}."
            )
        if self.static_veto_votes < 0:
            raise AdaptationError(
                f"static_veto_votes must be >= 0 (0: off), got {self.static_veto_votes}."
            )


class VoxelVotes:
    """Pseudo-label votes per voxel of one run (module doc): :meth:`add` every cloud's
    pseudo-labels, :meth:`freeze`, then :meth:`propagate`."""

    def __init__(self, config: PropagationConfig, num_classes: int) -> None:
        self.config = config
        self.c = num_classes
        self._dynamic = np.zeros(num_classes, dtype=bool)
        self._dynamic[[k for k in config.dynamic_classes if k < num_classes]] = True
        # (voxel keys, classes[, stamps]) per cloud; a key uses 63 bits, so it is never
        # combined with the class into one integer.
        self._static_parts: list[tuple[I64, U8]] = []
        self._dyn_parts: list[tuple[I64, U8, int]] = []
        self._frozen = False
        self.static_keys = np.zeros(0, np.int64)
        self.static_counts = np.zeros((0, num_classes), np.int32)
        self.dyn_keys = np.zeros(0, np.int64)
        self.dyn_classes = np.zeros(0, np.uint8)
        self.dyn_stamps = np.zeros(0, np.int64)
        self._static_totals = np.zeros(0, np.int32)

    def _keys(self, xyz: Floats) -> tuple[I64, Bool]:
        idx, ok = voxel_indices_within(xyz, self.config.voxel_size)
        # The map's uint64 keys seen as int64: the vote tables need equality and one order.
        return pack(idx).view(np.int64), ok

    def add(self, xyz: Floats, labels: U8, stamp_ns: int) -> None:
        """The pseudo-labels (``IGNORE`` skipped) of one cloud, cast at ``stamp_ns``."""
        if self._frozen:
            raise AdaptationError("votes were frozen; add every cloud before propagating.")
        keys, ok = self._keys(xyz)
        ok &= labels < self.c
        keys, lab = keys[ok], labels[ok]
        dyn = self._dynamic[lab]
        self._static_parts.append((keys[~dyn], lab[~dyn]))
        if dyn.any():
            self._dyn_parts.append((keys[dyn], lab[dyn], stamp_ns))

    def freeze(self) -> None:
        """Count the votes (after the last :meth:`add`)."""
        c = self.c
        keys = np.concatenate([p[0] for p in self._static_parts] or [np.zeros(0, np.int64)])
        lab = np.concatenate([p[1] for p in self._static_parts] or [np.zeros(0, np.uint8)])
        self.static_keys, rows = np.unique(keys, return_inverse=True)
        flat = np.bincount(rows * c + lab, minlength=self.static_keys.size * c)
        self.static_counts = flat.reshape(-1, c).astype(np.int32)
        self._static_totals = self.static_counts.sum(axis=1, dtype=np.int32)
        if self._dyn_parts:
            stamps = np.concatenate([np.full(p[0].size, p[2], np.int64) for p in self._dyn_parts])
            dyn_keys = np.concatenate([p[0] for p in self._dyn_parts])
            dyn_classes = np.concatenate([p[1] for p in self._dyn_parts])
            keep = ~self._vetoed_keys(dyn_keys)
            stamps, dyn_keys, dyn_classes = stamps[keep], dyn_keys[keep], dyn_classes[keep]
            order = np.argsort(stamps, kind="stable")
            self.dyn_stamps = stamps[order]
            self.dyn_keys = dyn_keys[order]
            self.dyn_classes = dyn_classes[order]
        self._static_parts, self._dyn_parts = [], []
        self._frozen = True

    def _vetoed_keys(self, keys: I64) -> Bool:
        """Voxels with at least ``static_veto_votes`` static votes (none when it is 0)."""
        veto = self.config.static_veto_votes
        if veto == 0:
            return np.zeros(keys.size, dtype=bool)
        support = np.zeros((keys.size, 1), np.int32)
        _add_counts(support, keys, self.static_keys, self._static_totals[:, None])
        return np.asarray(support[:, 0] >= veto)

    def vetoed(self, xyz: Floats, labels: U8) -> Bool:
        """``(N,)`` the pseudo-labels of a dynamic class whose voxel the static votes claim
        (module doc): not to be trusted."""
        if not self._frozen:
            raise AdaptationError("call freeze() after the last add() before vetoing.")
        out = np.zeros(labels.shape[0], dtype=bool)
        dyn = np.flatnonzero(self._dynamic[np.minimum(labels, self.c - 1)] & (labels < self.c))
        if dyn.size == 0:
            return out
        keys, ok = self._keys(xyz[dyn])
        out[dyn[ok]] = self._vetoed_keys(keys[ok])
        return out

    @property
    def num_voxels(self) -> int:
        """Voxels with a static vote."""
        return int(self.static_keys.size)

    def counts(self, keys: I64, stamp_ns: int) -> I32:
        """``(M, C)`` votes of the voxels ``keys`` that count for a scan at ``stamp_ns``."""
        out = np.zeros((keys.size, self.c), np.int32)
        _add_counts(out, keys, self.static_keys, self.static_counts)
        w = self.config.dynamic_window_ns
        lo = int(np.searchsorted(self.dyn_stamps, stamp_ns - w, side="left"))
        hi = int(np.searchsorted(self.dyn_stamps, stamp_ns + w, side="right"))
        if hi > lo:
            window_keys, window_classes = self.dyn_keys[lo:hi], self.dyn_classes[lo:hi]
            for k in np.unique(window_classes):
                uniq, n = np.unique(window_keys[window_classes == k], return_counts=True)
                column = np.zeros((keys.size, 1), np.int32)
                _add_counts(column, keys, uniq, n[:, None].astype(np.int32))
                out[:, k] += column[:, 0]
        return out

    def propagate(self, xyz: Floats, stamp_ns: int, where: Bool) -> U8:
        """``(N,) uint8`` propagated labels of the points ``where`` (``IGNORE`` elsewhere
        and where the votes are too few or too mixed)."""
        if not self._frozen:
            raise AdaptationError("call freeze() after the last add() before propagating.")
        out = np.full(xyz.shape[0], IGNORE, np.uint8)
        idx = np.flatnonzero(where)
        if idx.size == 0:
            return out
        keys, ok = self._keys(xyz[idx])
        idx, keys = idx[ok], keys[ok]
        votes = self.counts(keys, stamp_ns)
        total = votes.sum(axis=1)
        best = votes.argmax(axis=1)
        top = votes[np.arange(best.size), best]
        cfg = self.config
        good = (total >= cfg.min_votes) & (top >= cfg.min_purity * np.maximum(total, 1))
        out[idx[good]] = best[good].astype(np.uint8)
        return out


def _add_counts(
    out: I32,
    keys: I64,
    table_keys: I64,
    table: I32,
) -> None:
    """``out[i] += table[j]`` where ``table_keys[j] == keys[i]`` (``table_keys`` sorted)."""
    if table_keys.size == 0 or keys.size == 0:
        return
    pos = np.clip(np.searchsorted(table_keys, keys), 0, table_keys.size - 1)
    hit = table_keys[pos] == keys
    out[hit] += table[pos[hit]]
