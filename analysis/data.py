"""A dataset's splits as plain arrays, ready to ship to worker processes."""

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from analysis.errors import AnalysisError

PLANT = "plant"  # a split of real-plant trials, where a dataset has one


@dataclass
class Split:
    """One split: `X[:, j]` is feature j of the dataset; `groups` are trial indices."""

    X: np.ndarray  # (rows, features) float32, not normalised
    y: np.ndarray  # (rows,) int64
    groups: np.ndarray  # (rows,) int64 index into trial_ids, contiguous per trial
    trial_ids: list[str]
    t_s: np.ndarray

    def __len__(self) -> int:
        return len(self.y)

    def in_content_order(self) -> "Split":
        """The same rows trial by trial, the trials ordered by a digest of their labels
        and sample times (each trial's rows kept in time), groups renumbered.

        A model is fitted on its training rows in this order, because their order sets a
        forest's bootstrap draws and an LSTM's batches. The trials' ids start with their
        session's random uid, so the rows' own order (by id) changed whenever the same
        sessions were recorded again (a simulated study re-run from its seeds): the same
        bytes gave cells up to 8 points apart and false-slip counts of 24 and 91. Nor does
        a session folder's name (its start time) order sessions recorded side by side.
        The digest depends only on what a trial recorded and how it was labelled."""
        starts = np.flatnonzero(np.r_[True, np.diff(self.groups) != 0])
        ends = np.r_[starts[1:], len(self.groups)]
        digests = [
            hashlib.sha256(self.y[a:b].tobytes() + self.t_s[a:b].tobytes()).hexdigest()
            for a, b in zip(starts, ends, strict=True)
        ]
        ranked = sorted(range(len(starts)), key=lambda k: (digests[k], k))
        order = np.concatenate([np.arange(starts[k], ends[k]) for k in ranked])
        sizes = [ends[k] - starts[k] for k in ranked]
        return Split(
            self.X[order],
            self.y[order],
            np.repeat(np.arange(len(ranked), dtype=np.int64), sizes),
            [self.trial_ids[self.groups[starts[k]]] for k in ranked],
            self.t_s[order],
        )


@dataclass
class Data:
    """What the analysis needs of a dataset: features, normalisation, classes, splits."""

    features: list[dict]
    normalisation: dict
    classes: list[str]
    splits: dict[str, Split]
    info: dict = field(default_factory=dict)
    pca: dict | None = None  # the manifest's frame PCA (`camera_pca_*`), for online use

    @property
    def feature_names(self) -> list[str]:
        return [f["name"] for f in self.features]

    def split(self, name: str) -> Split:
        if name not in self.splits:
            raise AnalysisError(
                f"the dataset has no {name!r} split; it has {', '.join(self.splits) or 'none'}"
            )
        return self.splits[name]

    def take(self, split: "str | Split", names: list[str]) -> np.ndarray:
        """The raw columns `names` of a split (its name, or the split itself), in order."""
        index = [self.feature_names.index(n) for n in names]
        return (self.split(split) if isinstance(split, str) else split).X[:, index]


def from_dataset(dataset) -> Data:
    """Arrays of every split a `datasets.Dataset` has loaded; an empty split counts as absent."""
    splits = {}
    for name in dataset.frames:
        if len(dataset.frames[name]) == 0:
            continue
        a = dataset.arrays(name)
        ids, groups = np.unique(a.groups.astype(str), return_inverse=True)
        order = np.argsort(groups, kind="stable")
        if not np.array_equal(order, np.arange(len(order))):
            # rows are written trial by trial, sorted by id; keep that order if a table is not
            a = _reorder(a, order)
            groups = groups[order]
        splits[name] = Split(a.X, a.y, groups.astype(np.int64), ids.tolist(), a.t_s)
    return Data(
        features=list(dataset.manifest["features"]),
        normalisation=dataset.manifest["normalisation"],
        classes=dataset.classes,
        splits=splits,
        info=dataset_info(dataset),
        pca=dataset.manifest.get("pca"),
    )


def _reorder(a, order):
    from dataclasses import replace

    return replace(a, X=a.X[order], y=a.y[order], groups=a.groups[order], t_s=a.t_s[order])


def load_data(path: Path, splits: tuple[str, ...] | None = None) -> Data:
    """Load a dataset folder (`rig dataset build`) with every split it has, plant included."""
    import datasets

    path = Path(path)
    try:
        manifest = json.loads((path / "manifest.json").read_text())
        present = tuple(manifest.get("tables", {}))
    except (OSError, ValueError):
        present = ()  # datasets.load says what is wrong
    wanted = splits or present or ("train", "val", "test")
    missing = [s for s in wanted if present and s not in present]
    if missing:
        raise AnalysisError(
            f"{path} has no {', '.join(map(repr, missing))} split; it has {', '.join(present)}"
        )
    return from_dataset(datasets.load(path, splits=wanted))


def dataset_info(dataset) -> dict:
    """Where a dataset is and what identifies it: the manifest's sha256, camera, PCA."""
    m = dataset.manifest
    manifest_file = Path(dataset.path) / "manifest.json"
    return {
        "path": str(dataset.path),
        "name": Path(dataset.path).name,
        "manifest_sha256": hashlib.sha256(manifest_file.read_bytes()).hexdigest(),
        "format": m.get("format"),
        "camera": m.get("config", {}).get("camera"),
        "pca_sha256": digest(m.get("pca")),
        "splits": {
            s: {"trials": c.get("trials"), "outcomes": c.get("outcomes", {})}
            for s, c in m.get("splits", {}).items()
        },
        "trial_names": trial_names(m.get("sources", [])),
    }


def trial_names(sources: list[dict]) -> dict[str, str]:
    """How a person names each trial: its session folder and number, not its uid.

    Two sessions recorded in the same second under different parent folders have the
    same folder name; their trials then carry the session's uid as well, so that no two
    trials of a report share a name.
    """
    named = [s for s in sources if {"trial_id", "session", "trial"} <= set(s)]
    uids: dict[str, set] = {}
    for s in named:
        uids.setdefault(s["session"], set()).add(s.get("session_uid"))
    names = {}
    for s in named:
        session = s["session"]
        if len(uids[session]) > 1:
            session = f"{session} ({str(s.get('session_uid'))[:8]})"
        names[s["trial_id"]] = f"{session}/trial-{int(s['trial']):04d}"
    return names


def digest(obj) -> str:
    """sha256 of an object's canonical JSON."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()


def with_plant(data: Data, plant: Data, uses_pca: bool = False) -> Data:
    """`data` with every trial of another dataset (real plants) as its `plant` split.

    The other dataset must have the same feature columns, units and camera settings
    (and, where `uses_pca`, the same frame PCA); its trials keep their own ids.
    """
    if PLANT in data.splits:
        raise AnalysisError(
            f"{data.info.get('name')} has a plant split of its own; leave out the plant dataset"
        )
    ours = {f["name"]: (f.get("unit"), f.get("description")) for f in data.features}
    theirs = {f["name"]: (f.get("unit"), f.get("description")) for f in plant.features}
    if ours != theirs or data.info.get("camera") != plant.info.get("camera"):
        differ = sorted(n for n in ours.keys() | theirs.keys() if ours.get(n) != theirs.get(n))
        raise AnalysisError(
            f"plant dataset {plant.info.get('name')} has other features than "
            f"{data.info.get('name')} ({', '.join(differ[:4]) or 'camera settings'}); "
            "build both with the same rig and [camera] settings"
        )
    if uses_pca and data.info.get("pca_sha256") != plant.info.get("pca_sha256"):
        raise AnalysisError("the plant dataset's camera_pca_* come from another PCA")
    ours_ids = {t for s in data.splits.values() for t in s.trial_ids}
    shared = sorted(ours_ids & {t for s in plant.splits.values() for t in s.trial_ids})
    if shared:
        raise AnalysisError(
            f"plant dataset {plant.info.get('name')} shares {len(shared)} trial(s) with "
            f"{data.info.get('name')} (e.g. {shared[0]}): a plant score must come from trials "
            "the models never saw; build the plant dataset from other sessions"
        )
    parts = [plant.splits[s] for s in plant.splits]
    index = [plant.feature_names.index(n) for n in data.feature_names]
    offsets = np.cumsum([0] + [len(p.trial_ids) for p in parts])
    split = Split(
        np.concatenate([p.X[:, index] for p in parts]),
        np.concatenate([p.y for p in parts]),
        np.concatenate([p.groups + o for p, o in zip(parts, offsets, strict=False)]),
        [t for p in parts for t in p.trial_ids],
        np.concatenate([p.t_s for p in parts]),
    )
    outcomes: dict[str, int] = {}
    for s in plant.info.get("splits", {}).values():
        for k, v in s.get("outcomes", {}).items():
            outcomes[k] = outcomes.get(k, 0) + v
    info = dict(data.info)
    info["splits"] = dict(info.get("splits", {}))
    info["splits"][PLANT] = {"trials": len(split.trial_ids), "outcomes": outcomes}
    info["plant_dataset"] = {k: plant.info.get(k) for k in ("name", "path", "manifest_sha256")}
    splits = {**data.splits, PLANT: split}
    return Data(data.features, data.normalisation, data.classes, splits, info, data.pca)
