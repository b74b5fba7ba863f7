"""Labels, alignment to the 150 Hz board timeline, camera features, build and load.

Reads recorded trials through `acquisition.reader`; never imports a hardware backend.
"""

from typing import TYPE_CHECKING

from rig.lazy import lazy_exports

__getattr__, __all__ = lazy_exports(
    "datasets",
    {
        "autolabel": (
            "AutoLabelConfig",
            "propose",
        ),
        "build": (
            "BuildConfig",
            "build_dataset",
        ),
        "camera_features": ("CameraConfig",),
        "errors": (
            "BadInputError",
            "DatasetError",
            "LabelError",
        ),
        "labels": (
            "CLASS_RULE",
            "TrialLabels",
            "read_labels",
            "write_labels",
        ),
        "loader": (
            "Dataset",
            "load",
        ),
        "sources": ("QAConfig",),
    },
)

if TYPE_CHECKING:  # what type checkers see; at run time each is imported on first use
    from datasets.autolabel import AutoLabelConfig, propose
    from datasets.build import BuildConfig, build_dataset
    from datasets.camera_features import CameraConfig
    from datasets.errors import BadInputError, DatasetError, LabelError
    from datasets.labels import CLASS_RULE, TrialLabels, read_labels, write_labels
    from datasets.loader import Dataset, load
    from datasets.sources import QAConfig
