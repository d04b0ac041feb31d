"""A fixed-lag smoother on ``gtsam.ISAM2`` that eliminates the keyframes in time order.

``gtsam.IncrementalFixedLagSmoother`` marks, at every update, the keyframe it is about to
marginalise and everything below it in the Bayes tree, so that it becomes a leaf: on a
keyframe chain that is the path from the oldest keyframe to the root, i.e. the whole window is
re-eliminated at every update (measured: 163 of 262 variables in an update without
relinearisation, the whole window in one with it; docs/graph.md).

Here every (re-)elimination orders the keyframes oldest first and the shared states (magnetic
north, hard iron) last, through ISAM2's ordering groups. On such a tree the clique of keyframe
j lies below that of j + 1, so

- the oldest keyframe is always a leaf: marginalising it re-eliminates nothing;
- an update re-eliminates exactly the keyframes from the oldest one its factors touch onwards,
  plus the shared states: a normal update the newest two keyframes or so;
- relinearisation (every ``relinearizeSkip`` updates) is limited to the newest
  ``relin_keyframes`` keyframes; older ones keep their linearisation point until they are
  marginalised (the shared states are fixed anyway from the first marginalisation on, since the
  marginal factors hold them). So a relinearisation re-eliminates only that part of the window
  plus the keyframes its factors reach back to.

With ``relin_keyframes`` covering the lag this is the same estimator as gtsam's smoother
(tests/graph/test_fixed_lag.py). What keeps the time order (each measured to break it):

- gtsam hands the groups to CCOLAMD, which takes group numbers only below the number of variables
  it orders, so they count from the oldest keyframe the update re-eliminates;
- an update can re-eliminate states of keyframes just older than the oldest one its factors
  touch (seen: keyframe 3 in the 6th update, whose factors start at keyframe 4), so
  ``MARGIN_KEYFRAMES`` older keyframes are in time order too;
- once an update affects 65 % of the variables, ISAM2 re-eliminates everything in its own batch
  order, where keys outside the groups go first in any order: an update that would re-eliminate
  ``FULL_SHARE`` of the window re-eliminates all of it, with every keyframe in the groups, and if
  ISAM2 still switches with partial groups the window is re-eliminated in time order before
  anything is marginalised (:meth:`TimeOrderedFixedLag._reorder`).

Without these, ``marginalizeLeaves`` met a keyframe that was no longer a leaf and crashed the
process (docs/graph.md).

Keys: every non-shared key is a ``gtsam.Symbol`` whose index is its keyframe's index.
"""

from __future__ import annotations

import gtsam

MARGIN_KEYFRAMES = 4
"""Keyframes older than the oldest re-eliminated one that are put in time order too (see above)."""
FULL_SHARE = 0.4
"""An update that re-eliminates this share of the window is made to re-eliminate all of it, in time
order (ISAM2 itself switches to its own batch order at 65 %)."""


class TimeOrderedFixedLag:
    """Fixed-lag smoother: ``update(factors, values, k, t)`` adds keyframe k at time t (s) and
    marginalises the keyframes older than ``t - lag_s``; ``shared`` keys are never marginalised.
    ``relin_keyframes``: how many newest keyframes a relinearisation (every
    ``params.relinearizeSkip`` updates) reaches (None: the whole lag, gtsam's smoother)."""

    def __init__(self, lag_s: float, params: gtsam.ISAM2Params, shared: list[int], relin_keyframes: int | None) -> None:
        self.isam = gtsam.ISAM2(params)
        self.lag_s = lag_s
        self.shared = list(shared)
        self.relin_keyframes = relin_keyframes
        self._skip = int(params.relinearizeSkip)
        self._count = 0
        self.reorders = 0
        """How often ISAM2's own batch order had to be put back into time order (:meth:`_reorder`)."""
        self._marginalised = False
        self._keys: dict[int, list[int]] = {}  # keyframe -> its keys in the smoother
        self._t: dict[int, float] = {}
        self._reach: dict[int, int] = {}  # keyframe -> oldest keyframe a factor on it touches
        self._involved: set[int] = set()  # keys in some factor: ISAM2 knows no others in its tree

    def _keyframe(self, key: int) -> int | None:
        return None if key in self.shared else int(gtsam.Symbol(key).index())

    def update(self, factors: gtsam.NonlinearFactorGraph, values: gtsam.Values, k: int, t: float) -> None:
        self._count += 1
        for key in values.keys():
            j = self._keyframe(key)
            if j is not None and key not in self._keys.setdefault(j, []):
                self._keys[j].append(key)
        self._t[k] = t
        oldest = k
        for i in range(factors.size()):
            keys = factors.at(i).keys()
            self._involved.update(keys)
            touched = [j for j in map(self._keyframe, keys) if j is not None]
            if touched:
                lo = min(touched)
                oldest = min(oldest, lo)
                for j in touched:
                    self._reach[j] = min(self._reach.get(j, j), lo)
        low, top = min(self._keys), max(self._keys)
        params = gtsam.ISAM2UpdateParams()
        if self._count % self._skip == 0:
            if self.relin_keyframes is None or not self._marginalised:
                oldest = low
            else:
                first = max(low, top - self.relin_keyframes + 1)
                oldest = max(low, min([oldest] + [self._reach.get(j, j) for j in range(first, top + 1)]))
                params.noRelinKeys = _key_list(self._involved_keys(self.shared, range(low, first)))
        n_total = len(self._involved_keys(self.shared, range(low, top + 1)))
        n_ordered = len(self._involved_keys(self.shared, range(oldest, top + 1)))
        if n_ordered >= FULL_SHARE * n_total:
            oldest = low
        base = max(low, oldest - MARGIN_KEYFRAMES, top + 2 - n_ordered)
        params.constrainedKeys = self._groups(base, top)
        params.extraReelimKeys = _key_list(self._involved_keys([], range(oldest, top + 1), skip=values))
        result = self.isam.update(factors, values, params)
        if result.getBatchReorderTriggered() and base > low:
            self._reorder(low, top)
        old = [j for j in self._keys if self._t[j] < t - self.lag_s]
        leaves = self._involved_keys([], old)
        for j in old:
            self._involved.difference_update(self._keys.pop(j))
            del self._t[j]
            self._reach.pop(j, None)
        if leaves:
            self.isam.marginalizeLeaves(_key_list(leaves))
            self._marginalised = True

    def _involved_keys(self, first: list[int], keyframes, skip: gtsam.Values | None = None) -> list[int]:
        """The keys among ``first`` and those of ``keyframes`` that some factor holds, less those in ``skip``."""
        keys = [key for key in first if key in self._involved]
        for j in keyframes:
            keys += [key for key in self._keys.get(j, []) if key in self._involved and (skip is None or not skip.exists(key))]
        return keys

    def _groups(self, base: int, top: int) -> gtsam.KeyGroupMap:
        """Ordering groups: keyframes from ``base`` on in time order (0, 1, ...), the shared states last."""
        groups = gtsam.KeyGroupMap()
        for j in range(base, top + 1):
            for key in self._keys.get(j, []):
                if key in self._involved:
                    groups.insert2(key, j - base)
        for key in self.shared:
            if key in self._involved:
                groups.insert2(key, top - base + 1)
        return groups

    def _reorder(self, low: int, top: int) -> None:
        """Re-eliminate the whole window in time order, relinearising nothing.

        ISAM2 re-eliminates everything in its own order once an update affects 65 % of the
        variables; keys outside the groups then go first in any order, which breaks the time order.
        """
        self._count += 1
        params = gtsam.ISAM2UpdateParams()
        params.constrainedKeys = self._groups(low, top)
        params.extraReelimKeys = _key_list(self._involved_keys([], range(low, top + 1)))
        params.noRelinKeys = _key_list(self._involved_keys(self.shared, range(low, top + 1)))
        self.isam.update(gtsam.NonlinearFactorGraph(), gtsam.Values(), params)
        self.reorders += 1

    def calculateEstimate(self) -> gtsam.Values:
        return self.isam.calculateEstimate()

    def getFactors(self) -> gtsam.NonlinearFactorGraph:
        return self.isam.getFactorsUnsafe()


def _key_list(keys: list[int]) -> gtsam.KeyList:
    out = gtsam.KeyList()
    for key in keys:
        out.push_back(key)
    return out


class GtsamFixedLag:
    """``gtsam.IncrementalFixedLagSmoother`` behind :class:`TimeOrderedFixedLag`'s interface (every key
    stamped with its keyframe's time, the shared keys at every update): the reference it is measured
    against (``scripts/graph_benchmark.py --engines``, tests/graph/test_fixed_lag.py)."""

    def __init__(self, lag_s: float, params: gtsam.ISAM2Params, shared: list[int], relin_keyframes: int | None = None) -> None:
        del relin_keyframes  # gtsam relinearises the whole lag
        self.engine = gtsam.IncrementalFixedLagSmoother(lag_s, params)
        self.shared = list(shared)

    def update(self, factors: gtsam.NonlinearFactorGraph, values: gtsam.Values, k: int, t: float) -> None:
        self.engine.update(factors, values, {key: t for key in list(values.keys()) + self.shared})

    def calculateEstimate(self) -> gtsam.Values:
        return self.engine.calculateEstimate()

    def getFactors(self) -> gtsam.NonlinearFactorGraph:
        return self.engine.getFactors()

