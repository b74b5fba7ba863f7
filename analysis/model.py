"""A trained grasp-state model: its sensors, inputs, normalisation, settings and estimator."""

from dataclasses import dataclass, field

import numpy as np

from analysis.filters import majority
from analysis.forest import ForestConfig, predict_forest
from analysis.lstm import LSTMConfig, predict_lstm
from analysis.scaling import MinMax
from analysis.sensors import SensorSet

KINDS = ("rf", "lstm")


@dataclass
class GraspModel:
    """What `rig analyze train` makes and `persist` saves.

    `periodic` and `other` are the dataset columns it reads, in order; `estimator` is a
    fitted `RandomForestClassifier` (rf) or a PyTorch `state_dict` (lstm). `validation`
    holds the validation split's `Evaluation` right after training (never saved).
    """

    kind: str
    sensors: SensorSet
    periodic: list[str]
    other: list[str]
    scaler: MinMax
    config: ForestConfig | LSTMConfig
    classes: list[str]
    estimator: object
    meta: dict = field(default_factory=dict)
    validation: object = field(default=None, repr=False, compare=False)

    @property
    def inputs(self) -> list[str]:
        return [*self.periodic, *self.other]

    def predict(
        self,
        X: np.ndarray,
        groups: np.ndarray,
        jobs: int = 1,
        filter_window: int | None = None,
        device: str = "cpu",
    ) -> np.ndarray:
        """Class code of each row of raw (unnormalised) `X`, columns in `inputs` order.

        The model's own majority filter applies unless `filter_window` overrides it.
        """
        Xn = self.scaler.apply(X)
        if self.kind == "rf":
            p = len(self.periodic)
            raw = predict_forest(
                self.estimator, Xn[:, :p], Xn[:, p:], groups, self.config.window, jobs
            )
        else:
            raw = predict_lstm(self.estimator, Xn, groups, len(self.classes), self.config, device)
        window = self.config.filter if filter_window is None else filter_window
        return majority(raw, groups, len(self.classes), window)
