"""Grasp-state classifiers and the paper's evaluation, on datasets the suite builds.

Random forest (|FFT| of the IMU over causal 25-sample windows) and LSTM (15-sample
sequences, PyTorch as an optional extra), the 15-sample majority filter, per-class
metrics, the paper's event counts, the ablation and the sensor combinations, Markdown
reports with PNG figures. Reads datasets through `datasets`; never imports a hardware
backend, a protocol or the recorder.
"""

from typing import TYPE_CHECKING

from rig.lazy import lazy_exports

__getattr__, __all__ = lazy_exports(
    "analysis",
    {
        "ablation_study": ("ablation",),
        "combinations": (
            "BEST",
            "combos",
        ),
        "data": (
            "Data",
            "Split",
            "from_dataset",
            "load_data",
        ),
        "errors": (
            "AnalysisError",
            "FeatureMismatchError",
            "MissingExtraError",
            "UnknownSensorError",
        ),
        "events": (
            "EVENTS",
            "EventConfig",
            "count_events",
            "trial_events",
        ),
        "filters": ("majority",),
        "forest": ("ForestConfig",),
        "lstm": (
            "LSTMConfig",
            "has_torch",
        ),
        "metrics": ("classification",),
        "model": ("GraspModel",),
        "persist": (
            "check_features",
            "load",
            "save",
        ),
        "sensors": (
            "BASELINE",
            "PAPER_COMBINATIONS",
            "SENSORS",
            "SINGLE_SENSORS",
            "SensorSet",
            "sensor_set",
        ),
        "train": (
            "Evaluation",
            "evaluate",
            "fit",
        ),
    },
)

if TYPE_CHECKING:  # what type checkers see; at run time each is imported on first use
    from analysis.ablation_study import ablation
    from analysis.combinations import BEST, combos
    from analysis.data import Data, Split, from_dataset, load_data
    from analysis.errors import (
        AnalysisError,
        FeatureMismatchError,
        MissingExtraError,
        UnknownSensorError,
    )
    from analysis.events import EVENTS, EventConfig, count_events, trial_events
    from analysis.filters import majority
    from analysis.forest import ForestConfig
    from analysis.lstm import LSTMConfig, has_torch
    from analysis.metrics import classification
    from analysis.model import GraspModel
    from analysis.persist import check_features, load, save
    from analysis.sensors import (
        BASELINE,
        PAPER_COMBINATIONS,
        SENSORS,
        SINGLE_SENSORS,
        SensorSet,
        sensor_set,
    )
    from analysis.train import Evaluation, evaluate, fit
