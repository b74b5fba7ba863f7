"""Labels, alignment to the 150 Hz board timeline, camera features, build and load.

Reads recorded trials through `acquisition.reader`; never imports a hardware backend.
"""

from datasets.autolabel import AutoLabelConfig, propose
from datasets.build import BuildConfig, build_dataset
from datasets.camera_features import CameraConfig
from datasets.errors import BadInputError, DatasetError, LabelError
from datasets.labels import CLASS_RULE, TrialLabels, read_labels, write_labels
from datasets.load import Dataset, load
from datasets.sources import QAConfig

__all__ = [
    "CLASS_RULE",
    "AutoLabelConfig",
    "BadInputError",
    "BuildConfig",
    "CameraConfig",
    "Dataset",
    "DatasetError",
    "LabelError",
    "QAConfig",
    "TrialLabels",
    "build_dataset",
    "load",
    "propose",
    "read_labels",
    "write_labels",
]
