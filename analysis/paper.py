"""The paper's published figures, for a report to set its own beside.

The paper measured them on its real rig: 250 training, 50 validation and 50 test lab
trials, and 30 on real plants. Its single-sensor ablation (table 3) gives F1 per state on
the validation split only, for the random forest and the LSTM. A dataset of another rig,
or of the simulated one, is comparable cell by cell only as far as its trials are made
the same way (see the README's "Checking the world against the paper").
"""

from analysis.events import EVENTS

# F1 (%) per state, in the order of CLASSES, on the paper's validation split;
# per sensor: (random forest, LSTM)
PAPER_ABLATION: dict[str, tuple[tuple[int, int, int, int], tuple[int, int, int, int]]] = {
    "imu": ((96, 66, 97, 69), (97, 73, 99, 75)),
    "ir": ((98, 83, 100, 85), (96, 85, 99, 85)),
    "tension": ((96, 82, 100, 90), (94, 84, 100, 87)),
    "tactile": ((96, 85, 89, 86), (94, 85, 87, 83)),
    "camera_com": ((96, 71, 100, 82), (95, 74, 100, 89)),
    "camera_regions": ((95, 60, 100, 63), (96, 70, 100, 76)),
    "camera_pixels": ((93, 65, 100, 71), (95, 66, 100, 68)),
    "camera_pca": ((94, 73, 98, 71), (93, 72, 97, 72)),
}
CLASSES = ("no_slip", "slip", "failed_grasp", "successful_pick")
MODELS = ("rf", "lstm")
# its results table: per combination, per event in the order of analysis.events.EVENTS
# (missed slips, false slips, missed and false successful picks, missed and false failed
# grasps, unsustained successful picks), the counts as "test RF, test LSTM, plant RF,
# plant LSTM"; out of 50 test trials (25 failed, 25 picked) and 30 plant trials (15/15)
_RESULTS = {
    "imu+ir": "4 4 3 4|0 0 0 0|0 0 1 1|3 4 3 3|0 0 0 0|0 0 0 0|1 1 14 14",
    "imu+ir+tension": "2 2 2 2|0 0 0 0|1 1 0 0|3 3 1 2|0 0 0 0|0 0 0 0|1 1 5 4",
    "imu+ir+tactile": "3 3 2 2|0 0 0 0|2 2 2 2|3 4 3 3|0 0 0 0|0 0 0 0|1 1 13 13",
    "imu+ir+tension+tactile": "3 4 0 2|0 0 0 0|0 1 0 0|3 3 1 1|0 0 0 0|0 0 0 0|1 1 3 3",
    "imu+tension+tactile": "3 3 1 2|0 0 0 0|0 1 0 0|3 3 1 2|0 0 0 0|0 0 0 0|1 1 4 4",
    "imu+tension": "2 3 2 2|0 0 0 0|0 1 0 0|3 3 1 2|0 0 0 0|0 0 0 0|1 1 5 5",
    "imu+tactile": "3 3 2 3|0 0 0 0|2 2 2 2|3 3 3 3|0 0 0 0|0 0 0 0|2 2 14 14",
    "imu+ir+camera_com": "3 4 3 2|0 0 0 0|2 1 1 1|3 4 0 0|0 0 0 0|0 0 0 0|3 2 14 14",
    "imu+camera_com": "4 3 2 3|0 0 0 0|2 2 2 1|4 4 1 1|0 0 0 0|0 0 0 0|3 2 13 13",
    "imu+tension+camera_com": "3 4 2 2|0 0 0 0|1 1 1 1|3 3 2 2|0 0 0 0|0 0 0 0|1 1 5 4",
    "imu+ir+tension+tactile+camera_com": "3 3 1 2|0 0 0 0|0 0 0 0|2 3 1 1|0 0 0 0|0 0 0 0|1 1 2 3",
    "imu+tension+tactile+camera_com": "3 3 0 0|0 0 0 0|0 0 0 0|2 3 0 1|0 0 0 0|0 0 0 0|1 1 3 3",
}
PAPER_EVENTS: dict[str, dict[str, tuple[int, ...]]] = {
    combination: {
        event: tuple(int(x) for x in cell.split())
        for event, cell in zip(EVENTS, counts.split("|"), strict=True)
    }
    for combination, counts in _RESULTS.items()
}
PAPER_TRIALS = {"test": "50 trials (25 failed, 25 picked)", "plant": "30 trials (15/15)"}
# how close a cell must be to the paper's to count as reproducing it (F1 points)
WITHIN_POINTS = 10


def paper_f1(sensor: str, model: str, state: str) -> int | None:
    """The paper's validation F1 (%) for one sensor, model and state, if it gives one."""
    if sensor not in PAPER_ABLATION or model not in MODELS or state not in CLASSES:
        return None
    return PAPER_ABLATION[sensor][MODELS.index(model)][CLASSES.index(state)]


def paper_events(combination: str, event: str, split: str) -> tuple[int, int] | None:
    """The paper's (forest, LSTM) count of `event` for a combination on its test or plant
    split, if it gives one."""
    counts = PAPER_EVENTS.get(combination, {}).get(event)
    if counts is None or split not in PAPER_TRIALS:
        return None
    at = 0 if split == "test" else 2
    return counts[at], counts[at + 1]
