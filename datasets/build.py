"""`rig dataset build`: labelled sessions to Parquet tables and a manifest.

One row per 150 Hz board sample: trial id, session, trial, split, time, the features,
the load cell (not a feature) and the label. Splits hold whole trials. The camera's
latest frame is held until the next; PCA and the [0, 1] normalisation are fit on the
training split only and stored in the manifest; normalisation is applied by the model
pipeline (`Dataset.scaler()`), never baked into the tables. The same inputs give the
same bytes: trials are ordered by id, nothing depends on the clock or on the workers.
"""

import hashlib
import json
import multiprocessing
import os
from collections import Counter
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from datasets.camera_features import CameraConfig, apply_pca, fit_pca
from datasets.errors import BadInputError, DatasetError
from datasets.extract import NO_FRAME, Column, TrialTable, extract
from datasets.labels import CLASS_RULE, TrialLabels
from datasets.sources import QAConfig, TrialSource, discover
from datasets.splits import SESSION_ONLY_SPLITS, SPLITS, by_trial, check_fractions
from rig.errors import OutputExistsError
from rig.samples import GRASP_STATES

FORMAT = "rig-dataset/1"
MANIFEST = "manifest.json"
SKIP_HINT = "leave them out with skip_bad (the manifest then lists each and why)"
# the end states a split's `per_outcome` quota takes: the paper's test set is 25 failed
# grasps and 25 successful picks, its plant set 15 and 15, none held to the end
QUOTA_OUTCOMES = ("failed_grasp", "successful_pick")


@dataclass(frozen=True)
class BuildConfig:
    """How a dataset is built; everything here but `workers` goes into the manifest."""

    camera: CameraConfig = field(default_factory=CameraConfig)
    qa: QAConfig = field(default_factory=QAConfig)
    seed: int = 0
    # train, val, test; check_fractions refuses any other number of them
    fractions: tuple[float, ...] = (0.7, 0.15, 0.15)
    not_features: tuple[str, ...] = ("loadcell_counts",)
    compression: Literal["zstd", "snappy", "gzip", "brotli", "lz4", "none"] = "zstd"
    workers: int = 2
    # (split, n) for splits given by session: of each, the first n trials that end in a
    # failed grasp and the first n that end in a successful pick, in the order the
    # sessions were given and then by trial number; its other trials are left out
    per_outcome: tuple[tuple[str, int], ...] = ()

    def as_dict(self, split_mode: str) -> dict:
        d: dict[str, Any] = {
            "split": {"mode": split_mode},
            "camera": self.camera.as_dict(),
            "qa": self.qa.as_dict(),
            "not_features": list(self.not_features),
            "compression": self.compression,
            "timeline": "/board samples; other streams sample-and-hold (latest at or before)",
        }
        if split_mode == "by_trial":
            d["split"].update(seed=self.seed, fractions=list(self.fractions), stratify="outcome")
        if self.per_outcome:
            d["split"]["per_outcome"] = dict(self.per_outcome)
        return d


def build_dataset(
    out: Path,
    sessions: Sequence[Path] = (),
    by_session: dict[str, list[Path]] | None = None,
    config: BuildConfig | None = None,
    skip_bad: bool = False,
    overwrite: bool = False,
    log=lambda line: None,
) -> dict:
    """Build a dataset in `out`; returns its manifest.

    Either `sessions` with a seeded split by trial, or `by_session` mapping each split
    name (train, val, test, and optionally plant) to its sessions. Bad trials are
    refused (`BadInputError` naming each one) unless `skip_bad`, in which case they are
    left out and listed in the manifest.
    """
    cfg = config or BuildConfig()
    out = Path(out)
    _check_out(out, overwrite)
    mode = "by_session" if by_session else "by_trial"
    session_split: dict[Path, str] = {}
    if by_session:
        if sessions:
            raise DatasetError(
                "give sessions either as one list (split by trial) or by split, not both"
            )
        unknown = set(by_session) - set(SPLITS) - set(SESSION_ONLY_SPLITS)
        if unknown:
            raise DatasetError(f"unknown split(s): {', '.join(sorted(unknown))}")
        for split, paths in by_session.items():
            for p in paths:
                path = Path(p).resolve()
                if session_split.get(path, split) != split:
                    raise DatasetError(f"{p} is given for both {session_split[path]} and {split}")
                session_split[path] = split
        if not by_session.get("train"):
            raise DatasetError("a dataset needs a training split: give it at least one session")
    else:
        if not sessions:
            raise DatasetError("give at least one session")
        check_fractions(cfg.fractions)
        session_split = {Path(p).resolve(): "" for p in sessions}

    quotas = _check_quotas(cfg.per_outcome, by_session)
    sources, excluded, found = _sources(session_split)
    if mode == "by_trial":
        split_of = by_trial(
            {s.trial_id: _labels(s).outcome for s in sources}, cfg.seed, cfg.fractions
        )
    else:
        split_of = {s.trial_id: session_split[s.session_dir.resolve()] for s in sources}
    if excluded and not skip_bad:
        raise BadInputError([f"{e['trial_name']}: {e['reason']}" for e in excluded], SKIP_HINT)
    if mode == "by_trial":
        _refuse_empty_splits(split_of, cfg.fractions)
    # refused before the trials are read, where even every trial would not be enough
    _take_per_outcome(sources, split_of, quotas, list(session_split))
    for line in found:  # said once the inputs are known to be usable
        log(line)

    tables, late = _extract_all(sources, cfg, log), []
    for s in sources:
        if isinstance(tables.get(s.trial_id), str):
            late.append(_exclusion(s, tables.pop(s.trial_id)))
    if late and not skip_bad:
        raise BadInputError([f"{e['trial_name']}: {e['reason']}" for e in late], SKIP_HINT)
    excluded += late
    for e in excluded:
        log(f"left out {e['trial_name']}: {e['reason']}")
    used = [s for s in sources if s.trial_id in tables]
    used, unselected = _take_per_outcome(used, split_of, quotas, list(session_split))
    for split, n in quotas.items():
        left = sum(1 for e in unselected if e["split"] == split)
        log(
            f"{split}: the first {n} failed grasps and {n} successful picks; "
            f"{left} other trial(s) left out (the manifest's `unselected`)"
        )
    columns = _common_columns(used, tables)
    train = [s for s in used if split_of[s.trial_id] == "train"]
    if not train:
        raise DatasetError("no usable trial is in the training split; nothing to fit PCA on")

    pca = fit_pca(_train_thumbs([tables[s.trial_id] for s in train]), cfg.camera, cfg.seed)
    out.mkdir(parents=True, exist_ok=True)
    feature_cols = [c for c in columns if c.feature] + _camera_columns(cfg.camera)
    names = [*SPLITS, *(x for x in SESSION_ONLY_SPLITS if by_session and by_session.get(x))]
    split_tables = {}
    for split in names:
        members = [s for s in used if split_of[s.trial_id] == split]
        split_tables[split] = _split_table(split, members, tables, columns, cfg.camera, pca)
    tables_meta = {}
    for split, table in split_tables.items():
        path = out / f"{split}.parquet"
        pq.write_table(table, path, compression=cfg.compression)
        tables_meta[split] = {"file": path.name, "rows": table.num_rows, "sha256": _sha(path)}
    manifest = {
        "format": FORMAT,
        "classes": list(GRASP_STATES),
        "class_rule": CLASS_RULE,
        "config": cfg.as_dict(mode),
        "features": [c.as_dict() for c in feature_cols],
        "columns": _all_columns(columns, feature_cols),
        "splits": _split_counts(used, split_of, split_tables),
        "normalisation": _minmax(split_tables["train"], [c.name for c in feature_cols]),
        "pca": pca,
        "tables": tables_meta,
        "sources": [_source_entry(s, split_of[s.trial_id], tables[s.trial_id]) for s in used],
        "excluded": excluded,
        "unselected": unselected,
    }
    text = json.dumps(manifest, indent=1, allow_nan=False) + "\n"
    (out / MANIFEST).write_text(text)
    return manifest


def _check_quotas(per_outcome, by_session) -> dict[str, int]:
    """`per_outcome` as a dict, refused where it cannot apply."""
    quotas: dict[str, int] = {}
    for split, n in per_outcome:
        if not by_session:
            raise DatasetError(
                "per_outcome takes trials from sessions given by split (--train, --val, "
                "--test, --plant); a split by trial is stratified by outcome already"
            )
        if not by_session.get(split):
            given = ", ".join(k for k, v in by_session.items() if v)
            raise DatasetError(
                f"per_outcome names the {split} split, which is given no session (given: {given})"
            )
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise DatasetError(f"per_outcome {split}={n!r}: give a whole number of 1 or more")
        quotas[split] = n
    return quotas


def _take_per_outcome(sources, split_of, quotas, sessions) -> tuple[list, list[dict]]:
    """The sources less the trials each quota leaves out, and an entry for each of those.

    Of a split with a quota of n, the first n trials that end in each of QUOTA_OUTCOMES
    are kept, taking the sessions in the order given and each by trial number; a split
    with fewer than n of one of them is refused, saying what to record.
    """
    rank = {path: i for i, path in enumerate(sessions)}
    left_out: list[dict] = []
    for split, n in quotas.items():
        members = sorted(
            (s for s in sources if split_of[s.trial_id] == split),
            key=lambda s: (rank[s.session_dir.resolve()], s.trial),
        )
        taken: Counter = Counter()
        for s in members:
            outcome = _labels(s).outcome
            if outcome in QUOTA_OUTCOMES and taken[outcome] < n:
                taken[outcome] += 1
                continue
            why = "held to the end" if outcome not in QUOTA_OUTCOMES else f"past the first {n}"
            left_out.append(
                {**_exclusion(s, f"{outcome}, {why}: per_outcome {split}={n}"), "split": split}
            )
        short = [o for o in QUOTA_OUTCOMES if taken[o] < n]
        if short:
            held = ", ".join(f"{taken[o]} {o}" for o in QUOTA_OUTCOMES)
            raise DatasetError(
                f"the {split} split's usable trials end in {held}; per_outcome {split}={n} "
                f"needs {n} of each: record another session and give it for {split} too, "
                "or ask for fewer"
            )
    left = {e["trial_id"] for e in left_out}
    left_out.sort(key=lambda e: e["trial_id"])
    return [s for s in sources if s.trial_id not in left], left_out


def _refuse_empty_splits(split_of: dict[str, str], fractions) -> None:
    """A split that is asked for (a fraction above 0) must get at least one trial."""
    counts = Counter(split_of.values())
    empty = [s for s, f in zip(SPLITS, fractions, strict=True) if f > 0 and not counts[s]]
    if empty:
        shown = " ".join(f"{f:g}" for f in fractions)
        raise DatasetError(
            f"the {' and '.join(empty)} split would hold 0 of the {len(split_of)} usable "
            f"trials (fractions {shown}, stratified by outcome): record more trials, or give "
            "fractions that leave that split out (0), or split by session"
        )


def _check_out(out: Path, overwrite: bool) -> None:
    if out.exists() and not out.is_dir():
        raise DatasetError(f"{out} is a file, not a folder for the dataset")
    if out.exists() and any(out.iterdir()) and not overwrite:
        raise OutputExistsError(f"{out} is not empty; a dataset goes into a new folder")


def _sources(session_split) -> tuple[list[TrialSource], list[dict], list[str]]:
    sources: list[TrialSource] = []
    excluded: list[dict] = []
    seen: dict[str, Path] = {}
    lines: list[str] = []
    for path in session_split:
        found = discover(path)
        for s in found:
            if s.session_uid in seen and seen[s.session_uid] != path:
                raise DatasetError(f"{path} and {seen[s.session_uid]} are the same session")
            seen[s.session_uid] = path
            if s.problem:
                excluded.append(_exclusion(s, s.problem))
            else:
                sources.append(s)
        lines.append(f"{path.name}: {len(found)} trials")
    sources.sort(key=lambda s: s.trial_id)
    excluded.sort(key=lambda e: e["trial_id"])
    return sources, excluded, lines


def _exclusion(s: TrialSource, reason: str) -> dict:
    return {
        "trial_id": s.trial_id,
        "trial_name": s.name,
        "session": s.session_name,
        "trial": s.trial,
        "file": str(s.path) if s.path else None,
        "reason": reason,
    }


def _extract_all(sources: list[TrialSource], cfg: BuildConfig, log):
    args = [(s, cfg.camera, cfg.qa, cfg.not_features) for s in sources]
    workers = max(1, min(cfg.workers, len(sources)))
    if workers == 1:
        results = [extract(*a) for a in args]
    else:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["datasets.extract"])
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_quiet_worker) as pool:
            chunk = max(1, len(args) // (workers * 8))
            pending = pool.map(_extract_packed, args, chunksize=chunk)
            import sklearn.decomposition  # noqa: F401 - the PCA fit's import, while workers read

            results = list(pending)
    log(f"read {len(sources)} trials")
    return {s.trial_id: r for s, r in zip(sources, results, strict=True)}


def _extract_packed(a):
    return extract(*a)


def _quiet_worker() -> None:
    import cv2

    cv2.setNumThreads(1)  # one process per core already
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def _common_columns(used: list[TrialSource], tables: dict[str, TrialTable]) -> list[Column]:
    if not used:
        raise DatasetError("no usable trial is left")
    first = tables[used[0].trial_id].columns
    for s in used[1:]:
        if tables[s.trial_id].columns != first:
            raise DatasetError(
                f"{s.name} declares other /board features than {used[0].name}; "
                "build datasets from one kind of rig at a time"
            )
    return first


def _train_thumbs(train: list[TrialTable]) -> np.ndarray:
    distinct: dict[bytes, np.ndarray] = {}
    for table in train:
        for key, thumb in zip(table.frame_keys, table.thumbs, strict=True):
            distinct.setdefault(key, thumb)
    return np.array([distinct[k] for k in sorted(distinct)], dtype=np.float32)


def _camera_columns(camera: CameraConfig) -> list[Column]:
    return [Column(n, u, "/camera/image", "image", (), d) for n, u, d in camera.columns()]


def _held_pcs(table: TrialTable, pca: dict) -> np.ndarray:
    """Each sample's frame's principal components; 0 (the mean frame) before the first."""
    pcs = apply_pca(table.thumbs, pca)[table.thumb_row]
    pcs[table.thumb_row == NO_FRAME] = 0.0
    return pcs


def _split_table(split, members, tables, columns, camera, pca) -> pa.Table:
    board_cols = [c for c in columns if c.source == "/board"]
    parts = [tables[s.trial_id] for s in members]
    by_id = {s.trial_id: s for s in members}
    n = sum(len(p.t_ns) for p in parts)

    def cat(get, dtype, width=None):
        if not parts:
            return np.empty((0, width) if width else 0, dtype=dtype)
        return np.concatenate([get(p) for p in parts]).astype(dtype, copy=False)

    data = {
        "trial_id": pa.array(cat(lambda p: np.full(len(p.t_ns), p.trial_id), object), pa.string()),
        "session": pa.array(
            cat(lambda p: np.full(len(p.t_ns), by_id[p.trial_id].session_name), object),
            pa.string(),
        ),
        "trial": pa.array(cat(lambda p: np.full(len(p.t_ns), by_id[p.trial_id].trial), np.int32)),
        "split": pa.array([split] * n, pa.string()),
        "t_ns": pa.array(cat(lambda p: p.t_ns, np.int64)),
        "t_s": pa.array(cat(lambda p: p.t_s, np.float64)),
    }
    board = cat(lambda p: p.board, np.float32, len(board_cols))
    for j, col in enumerate(board_cols):
        if col.feature:
            data[col.name] = pa.array(board[:, j])
    cam = cat(lambda p: p.camera, np.float32, camera.segment_width)
    pcs = cat(lambda p: _held_pcs(p, pca), np.float32, camera.pca_components)
    names = [name for name, _, _ in camera.columns()]
    for j, name in enumerate(names[: camera.segment_width]):
        data[name] = pa.array(cam[:, j])
    for j, name in enumerate(names[camera.segment_width :]):
        data[name] = pa.array(pcs[:, j])
    for j, col in enumerate(board_cols):  # not features: after them, as in the manifest
        if not col.feature:
            data[col.name] = pa.array(board[:, j])
    data["loadcell_force_n"] = pa.array(cat(lambda p: p.loadcell, np.float32))
    codes = cat(lambda p: p.labels, np.int8)
    data["label"] = pa.array(np.array(GRASP_STATES, dtype=object)[codes], pa.string())
    data["label_code"] = pa.array(codes)
    return pa.table(data)


def _all_columns(columns: list[Column], feature_cols: list[Column]) -> list[dict]:
    ids = [
        {"name": "trial_id", "unit": "", "feature": False, "description": "session uid[:8]-NNNN"},
        {"name": "session", "unit": "", "feature": False, "description": "session folder"},
        {"name": "trial", "unit": "", "feature": False, "description": "trial number"},
        {"name": "split", "unit": "", "feature": False, "description": "train, val or test"},
        {"name": "t_ns", "unit": "ns", "feature": False, "description": "session clock"},
        {"name": "t_s", "unit": "s", "feature": False, "description": "since the trial's start"},
    ]
    tail = [
        {"name": "label", "unit": "", "feature": False, "description": "class, by class_rule"},
        {"name": "label_code", "unit": "", "feature": False, "description": "index in classes"},
    ]
    report = [c.as_dict() for c in columns if not c.feature]
    return ids + [c.as_dict() for c in feature_cols] + report + tail


def _split_counts(used, split_of, split_tables) -> dict:
    out = {}
    for split in split_tables:
        members = [s for s in used if split_of[s.trial_id] == split]
        codes = split_tables[split].column("label_code").to_numpy()
        counts = Counter(codes.tolist())
        out[split] = {
            "trials": len(members),
            "samples": int(len(codes)),
            "classes": {name: int(counts.get(i, 0)) for i, name in enumerate(GRASP_STATES)},
            "outcomes": dict(sorted(Counter(s.labels.outcome for s in members).items())),
            "trial_ids": [s.trial_id for s in members],
        }
    return out


def _minmax(train: pa.Table, names: list[str]) -> dict:
    lo, hi = {}, {}
    for name in names:
        values = train.column(name).to_numpy()
        lo[name] = float(np.min(values)) if len(values) else 0.0
        hi[name] = float(np.max(values)) if len(values) else 1.0
    return {
        "method": "minmax to [0, 1], (x - min) / (max - min); a constant column maps to 0",
        "fit_on": "train",
        "min": lo,
        "max": hi,
    }


def _labels(s: TrialSource) -> TrialLabels:
    """The labels of a usable source (discover gives every source without them a problem)."""
    if s.labels is None:
        raise DatasetError(f"{s.trial_id} has no labels: label it first (rig label)")
    return s.labels


def _source_entry(s: TrialSource, split: str, table: TrialTable) -> dict:
    lab = _labels(s)
    return {
        "trial_id": s.trial_id,
        "session": s.session_name,
        "session_uid": s.session_uid,
        "trial": s.trial,
        "file": str(s.path),
        "sha256": table.sha256,
        "split": split,
        "samples": int(len(table.t_ns)),
        "outcome": lab.outcome,
        "slipped": lab.slipped,
        "labels": {
            "file": str(s.labels_path) if s.labels_path else None,
            "sha256": _sha(s.labels_path) if s.labels_path else None,
            "revision": lab.revision,
            "source": lab.source,
            "labeller": lab.labeller,
            "method": lab.method.get("name", ""),
        },
        "superseded": s.superseded,
        "camera_samples_before_first_frame": table.camera_held_early,
    }


def _sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
