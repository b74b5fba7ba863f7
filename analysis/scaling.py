"""Min–max normalisation to [0, 1], fit on the training split."""

from dataclasses import dataclass

import numpy as np

from analysis.errors import AnalysisError


@dataclass(frozen=True)
class MinMax:
    """`(x - min) / (max - min)` per column; a constant column maps to 0."""

    names: tuple[str, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]

    @classmethod
    def from_manifest(cls, normalisation: dict, names: list[str]) -> "MinMax":
        """The dataset's stored training min and max of `names`."""
        if normalisation.get("fit_on") != "train":
            raise AnalysisError("the dataset's normalisation was not fit on its training split")
        return cls(
            tuple(names),
            tuple(float(normalisation["min"][n]) for n in names),
            tuple(float(normalisation["max"][n]) for n in names),
        )

    @classmethod
    def fit(cls, X: np.ndarray, names: list[str]) -> "MinMax":
        return cls(tuple(names), tuple(X.min(axis=0).tolist()), tuple(X.max(axis=0).tolist()))

    def apply(self, X: np.ndarray) -> np.ndarray:
        lo = np.asarray(self.lo, dtype=np.float64)
        span = np.asarray(self.hi, dtype=np.float64) - lo
        safe = np.where(span > 0, span, 1.0)
        out = (np.asarray(X, dtype=np.float64) - lo) / safe
        out[:, span <= 0] = 0.0
        return out.astype(np.float32)

    def as_dict(self) -> dict:
        return {
            "method": "minmax to [0, 1] with the training split's min and max",
            "min": dict(zip(self.names, self.lo, strict=True)),
            "max": dict(zip(self.names, self.hi, strict=True)),
        }

    @classmethod
    def from_dict(cls, d: dict) -> "MinMax":
        names = list(d["min"])
        return cls(
            tuple(names), tuple(d["min"][n] for n in names), tuple(d["max"][n] for n in names)
        )
