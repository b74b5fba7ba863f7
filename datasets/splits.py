"""Assign whole trials to train / validation / test; never rows.

Two ways, as the paper collected its sets: by whole session (`by_session`, which may add
a `plant` set of real-plant sessions to train / val / test), or by trial
drawn from a seed and stratified by the labelled outcome (`by_trial`): within each
outcome, trials sorted by id are shuffled with `numpy.random.default_rng(seed)` and cut
by the fractions with the largest-remainder rule, so each split gets its share of each
outcome and the same inputs always give the same split. A split with a fraction above 0
that rounding left empty takes one trial from the largest split, where it can spare one.
"""

import numpy as np

from datasets.errors import DatasetError

SPLITS = ("train", "val", "test")
# sets that only come whole, by session: the paper's real-plant trials
SESSION_ONLY_SPLITS = ("plant",)


def by_trial(outcomes: dict[str, str], seed: int, fractions=(0.7, 0.15, 0.15)) -> dict[str, str]:
    """Split for each trial id, stratified by its outcome."""
    fractions = check_fractions(fractions)
    rng = np.random.default_rng(seed)
    out: dict[str, str] = {}
    orders: dict[str, list[str]] = {}
    for outcome in sorted(set(outcomes.values())):
        ids = sorted(t for t, o in outcomes.items() if o == outcome)
        order = [ids[i] for i in rng.permutation(len(ids))]
        orders[outcome] = order
        counts = _largest_remainder(len(ids), fractions)
        start = 0
        for split, count in zip(SPLITS, counts, strict=True):
            for trial_id in order[start : start + count]:
                out[trial_id] = split
            start += count
    _fill_empty_splits(out, outcomes, orders, fractions)
    return out


def _fill_empty_splits(out, outcomes, orders, fractions) -> None:
    """A split with a fraction above 0 gets a trial whenever the largest split can spare one.

    Rounding within each outcome can leave a small split with no trial at all (three
    outcomes of four trials at 0.7 / 0.15 / 0.15 give the test split none): then the
    last-drawn trial of the most common outcome in the largest split moves to it.
    """
    for split, fraction in zip(SPLITS, fractions, strict=True):
        if fraction <= 0 or split in out.values():
            continue
        sizes = {s: sum(1 for v in out.values() if v == s) for s in SPLITS}
        donor = max(SPLITS, key=lambda s: (sizes[s], -SPLITS.index(s)))
        if sizes[donor] < 2:
            return  # too few trials: the build names the empty split
        candidates = [
            (sum(1 for t in order if out[t] == donor), outcome) for outcome, order in orders.items()
        ]
        _, outcome = max(candidates)
        moved = [t for t in orders[outcome] if out[t] == donor][-1]
        out[moved] = split


def check_fractions(fractions) -> np.ndarray:
    f = np.asarray(fractions, dtype=float)
    if f.shape != (3,) or (f < 0).any() or not np.isclose(f.sum(), 1.0):
        raise DatasetError("split fractions must be three non-negative numbers that sum to 1")
    return f


def _largest_remainder(n: int, fractions: np.ndarray) -> list[int]:
    exact = fractions * n
    counts = np.floor(exact).astype(int)
    # ties go to the earlier split (train first), so the training set is never starved
    for i in sorted(range(3), key=lambda i: (-(exact[i] - counts[i]), i))[: n - counts.sum()]:
        counts[i] += 1
    return counts.tolist()
