"""Errors of the analysis package; all are `RigError`s, so the CLI exits 2 with one line."""

from rig.errors import RigError


class AnalysisError(RigError):
    """A model cannot be trained, loaded or evaluated as asked."""


class UnknownSensorError(AnalysisError):
    """A sensor set names a sensor that does not exist."""


class FeatureMismatchError(AnalysisError):
    """A model was given a dataset whose feature columns are not the ones it was trained on."""


class MissingExtraError(AnalysisError):
    """An optional dependency (PyTorch for the LSTM) is not installed."""
