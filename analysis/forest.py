"""The paper's random forest: |FFT| of the IMU over causal 25-sample windows, the rest as is."""

from dataclasses import asdict, dataclass

import numpy as np
from sklearn.ensemble import RandomForestClassifier

from analysis.errors import AnalysisError
from analysis.windows import fft_features, strided_rows, trial_batches

PREDICT_CHUNK = 65536  # rows of window features built and predicted at a time


@dataclass(frozen=True)
class ForestConfig:
    """Random-forest settings; the forest's own are the paper's (scikit-learn's defaults).

    `stride` keeps every stride-th training window of each trial (neighbouring windows
    share all but one sample); `max_samples` is the fraction of those rows each tree's
    bootstrap draws (None: as many as there are). The paper used neither; the defaults,
    stride 5 and max_samples 0.5, fit a 250-trial training split in well under two
    minutes on 2 cores for a test-F1 cost below 0.001 per class (docs/benchmarks.md);
    `stride=1, max_samples=None` is the paper's full fit. `filter` is the majority-vote
    window applied to predictions (0: none, as the paper's forest). `class_weight` is
    scikit-learn's (None, as the paper).
    """

    n_estimators: int = 100
    criterion: str = "gini"
    max_features: str | float | None = "sqrt"
    max_samples: float | None = 0.5
    stride: int = 5
    window: int = 25
    filter: int = 0
    class_weight: str | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.max_samples is not None and not 0 < self.max_samples <= 1:
            raise AnalysisError(f"max_samples is a fraction in (0, 1], not {self.max_samples}")
        if self.window < 2:
            raise AnalysisError(f"the FFT window needs at least 2 samples, not {self.window}")

    def as_dict(self) -> dict:
        return asdict(self)


def fit_forest(
    periodic: np.ndarray,
    other: np.ndarray,
    y: np.ndarray,
    groups: np.ndarray,
    config: ForestConfig,
    jobs: int = 1,
) -> RandomForestClassifier:
    """Fit on normalised columns of the training split; `jobs` is scikit-learn's n_jobs."""
    rows = strided_rows(groups, config.stride)
    X = fft_features(periodic, other, groups, config.window, rows)
    forest = RandomForestClassifier(
        n_estimators=config.n_estimators,
        criterion=config.criterion,
        max_features=config.max_features,
        max_samples=config.max_samples,
        class_weight=config.class_weight,
        random_state=config.seed,
        n_jobs=jobs,
    )
    forest.fit(X, y[rows])
    return forest


def predict_forest(
    forest: RandomForestClassifier,
    periodic: np.ndarray,
    other: np.ndarray,
    groups: np.ndarray,
    window: int,
    jobs: int = 1,
) -> np.ndarray:
    """Class code of every row (unfiltered)."""
    forest.n_jobs = jobs
    out = np.empty(len(groups), dtype=np.int64)
    for a, b in trial_batches(groups, PREDICT_CHUNK):
        X = fft_features(periodic[a:b], other[a:b], groups[a:b], window)
        out[a:b] = forest.predict(X)
    return out
