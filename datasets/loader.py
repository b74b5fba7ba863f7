"""`datasets.load(DIR)`: a built dataset's splits as pandas frames or numpy arrays."""

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from datasets.build import FORMAT, MANIFEST
from datasets.errors import DatasetError


@dataclass(frozen=True)
class SplitArrays:
    """One split as arrays: `X[:, j]` is `feature_names[j]`, `y` indexes `classes`."""

    X: np.ndarray  # (rows, features) float32, not normalised
    y: np.ndarray  # (rows,) int64 class codes
    groups: np.ndarray  # (rows,) trial id of each row, for GroupKFold and friends
    t_s: np.ndarray  # (rows,) seconds since the trial's start
    feature_names: list[str]
    classes: list[str]


@dataclass
class Dataset:
    """A built dataset: its manifest and one pandas frame per split."""

    path: Path
    manifest: dict
    frames: dict[str, pd.DataFrame]

    def __getitem__(self, split: str) -> pd.DataFrame:
        if split not in self.frames:
            raise DatasetError(f"no split {split!r}; splits are {', '.join(self.frames)}")
        return self.frames[split]

    @property
    def feature_names(self) -> list[str]:
        return [f["name"] for f in self.manifest["features"]]

    @property
    def units(self) -> dict[str, str]:
        return {f["name"]: f["unit"] for f in self.manifest["features"]}

    @property
    def classes(self) -> list[str]:
        return list(self.manifest["classes"])

    @property
    def normalisation(self) -> dict:
        return self.manifest["normalisation"]

    def arrays(self, split: str, features: list[str] | None = None) -> SplitArrays:
        """The split as numpy arrays; `features` picks and orders columns (default: all)."""
        frame = self[split]
        names = list(features) if features is not None else self.feature_names
        unknown = [n for n in names if n not in self.feature_names]
        if unknown:
            raise DatasetError(f"not feature columns of this dataset: {', '.join(unknown)}")
        return SplitArrays(
            X=frame[names].to_numpy(dtype=np.float32),
            y=frame["label_code"].to_numpy(dtype=np.int64),
            groups=frame["trial_id"].to_numpy(dtype=object),
            t_s=frame["t_s"].to_numpy(dtype=np.float64),
            feature_names=names,
            classes=self.classes,
        )

    def scaler(self, features: list[str] | None = None):
        """A fitted scikit-learn `MinMaxScaler` with the training split's stored min and max."""
        from sklearn.preprocessing import MinMaxScaler

        names = list(features) if features is not None else self.feature_names
        norm = self.normalisation
        bounds = np.array([[norm["min"][n] for n in names], [norm["max"][n] for n in names]])
        return MinMaxScaler().fit(bounds)


def load(path: Path, splits=None, verify: bool = True) -> Dataset:
    """Open a dataset folder made by `rig dataset build`.

    `splits` names the tables to read (default: every one it has — train, val, test and,
    where it was built with one, plant). Returns a `Dataset`: `ds["train"]` is a pandas
    frame (one row per 150 Hz sample),
    `ds.arrays("train")` gives `X, y, groups, t_s, feature_names, classes`, and
    `ds.scaler()` the [0, 1] normalisation fit on the training split. With `verify`, each
    table's sha256 is checked against the manifest.
    """
    path = Path(path)
    file = path / MANIFEST
    if not file.exists():
        raise DatasetError(f"{path} is not a dataset (no {MANIFEST}); build one first")
    try:
        manifest = json.loads(file.read_text())
    except json.JSONDecodeError as e:
        raise DatasetError(f"{file} cannot be read: {e}") from e
    if manifest.get("format") != FORMAT:
        raise DatasetError(f"{file} is format {manifest.get('format')!r}, not {FORMAT!r}")
    frames = {}
    for split in manifest["tables"] if splits is None else splits:
        meta = manifest["tables"].get(split)
        if meta is None:
            raise DatasetError(f"{path} has no {split!r} split")
        table_path = path / meta["file"]
        if verify and hashlib.sha256(table_path.read_bytes()).hexdigest() != meta["sha256"]:
            raise DatasetError(f"{table_path} does not match its sha256 in the manifest")
        frames[split] = pq.read_table(table_path).to_pandas()
    return Dataset(path, manifest, frames)
