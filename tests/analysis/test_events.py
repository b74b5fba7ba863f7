"""The paper's event counts on hand-built label and prediction sequences.

Sequences are written as runs: "N10 S5 F20" is 10 no_slip, 5 slip, 20 failed_grasp
samples. Most tests use a 10 Hz config so the numbers stay small: tolerance T = 2
samples, merge gap G = 3, minimum duration D = 2, revert R = 4.
"""

import numpy as np
import pytest

from analysis.errors import AnalysisError
from analysis.events import EVENTS, EventConfig, count_events, episodes, trial_events

CLASSES = ["no_slip", "slip", "failed_grasp", "successful_pick"]
CODE = {"N": 0, "S": 1, "F": 2, "P": 3}
CFG = EventConfig(rate_hz=10, tolerance_s=0.2, merge_gap_s=0.3, min_duration_s=0.2, revert_s=0.4)


def seq(text: str) -> np.ndarray:
    return np.concatenate([np.full(int(run[1:]), CODE[run[0]]) for run in text.split()])


def counts(labels: str, predicted: str, config: EventConfig = CFG) -> dict:
    y, p = seq(labels), seq(predicted)
    assert len(y) == len(p), "a test's sequences must be equally long"
    return trial_events(y, p, CLASSES, config).counts


def only(**expected) -> dict:
    return {ev: expected.get(ev, 0) for ev in EVENTS}


def test_defaults_in_samples_at_150_hz():
    cfg = EventConfig()
    assert [cfg.samples(s) for s in (cfg.tolerance_s, cfg.merge_gap_s)] == [30, 15]
    assert [cfg.samples(s) for s in (cfg.min_duration_s, cfg.revert_s)] == [3, 15]


@pytest.mark.parametrize(
    "labels", ["N10 S5 F20", "N10 S5 N5 P20", "N30 P20", "N20 F20", "N15 S5 N10"]
)
def test_perfect_predictions_count_nothing(labels):
    assert counts(labels, labels) == only()


def test_missed_slip():
    assert counts("N10 S5 F20", "N15 F20") == only(missed_slip=1)


def test_slip_detected_late_within_tolerance_is_not_missed():
    # predicted slip starts 1 sample after the labelled slip ends: inside [a - T, b + T)
    assert counts("N10 S5 F20", "N16 S2 F17") == only()


def test_slip_predicted_exactly_tolerance_after_the_label_is_missed_and_false():
    # label slip [10, 15); prediction [17, 19) starts at b + T = 17: outside
    assert counts("N10 S5 N15", "N17 S2 N11") == only(missed_slip=1, false_slip=1)
    assert counts("N10 S5 N15", "N16 S2 N12") == only()


def test_false_slip():
    assert counts("N30 P20", "N10 S3 N17 P20") == only(false_slip=1)


def test_slip_blip_shorter_than_minimum_is_not_false():
    assert counts("N30 P20", "N10 S1 N19 P20") == only()


def test_two_slip_intervals_one_missed():
    labels = "N10 S4 N10 S4 N10 F10"
    assert counts(labels, "N10 S4 N24 F10") == only(missed_slip=1)


def test_slip_at_the_very_end_detected_by_its_last_sample():
    # the trial ends while slipping; one predicted slip sample detects it
    assert counts("N30 S3", "N32 S1") == only()


def test_a_one_sample_slip_detected_by_a_two_sample_prediction():
    # any predicted sample detects (the minimum duration is for false events only)
    assert counts("N20 S1 P20", "N19 S2 P20") == only()


def test_slip_at_the_very_end_missed():
    assert counts("N30 S3", "N33") == only(missed_slip=1)


def test_false_slip_at_the_very_end_needs_the_minimum_duration():
    assert counts("N20 F10", "N20 F9 S1") == only()
    assert counts("N20 F10", "N20 F8 S2") == only(false_slip=1)


def test_missed_successful_pick():
    assert counts("N20 P20", "N40") == only(missed_successful_pick=1)


def test_pick_predicted_just_before_separation_is_connected():
    # starts 1 sample before separation (within T) and holds: neither false nor missed
    assert counts("N20 P20", "N19 P21") == only()


def test_pick_called_early_that_runs_into_the_separation_is_false_not_missed():
    assert counts("N30 P20", "N10 P40") == only(false_successful_pick=1)


def test_false_successful_pick_while_attached():
    assert counts("N30 P20", "N10 P4 N16 P20") == only(false_successful_pick=1)


def test_flickering_false_pick_is_one_event():
    # three one-sample pulses a sample apart join into one episode (gaps < G)
    assert counts("N30 P20", "N5 P1 N1 P1 N1 P1 N20 P20") == only(false_successful_pick=1)


def test_pulses_farther_apart_than_the_merge_gap_are_separate():
    assert counts("N40 P20", "N5 P2 N5 P2 N26 P20") == only(false_successful_pick=2)


def test_false_pick_in_a_failed_grasp_before_the_failure():
    assert counts("N30 F20", "N10 P5 N15 F20") == only(false_successful_pick=1)


def test_missed_failed_grasp_called_a_pick():
    # a pick after the failure is the failure missed, not a false pick
    assert counts("N20 F20", "N20 P20") == only(missed_failed_grasp=1)


def test_failure_called_then_read_as_a_pick_is_missed():
    assert counts("N20 F20", "N20 F5 P15") == only(missed_failed_grasp=1)
    assert counts("N20 F20", "N20 F5 P3 F12") == only()  # shorter than R: a flicker


def test_false_failed_grasp_on_a_pick():
    assert counts("N20 P20", "N20 F20") == only(false_failed_grasp=1, missed_successful_pick=1)


def test_false_failed_grasp_before_the_failure():
    assert counts("N30 F20", "N10 F3 N17 F20") == only(false_failed_grasp=1)


def test_failure_called_early_that_runs_into_the_failure_is_false_not_missed():
    assert counts("N30 F20", "N10 F40") == only(false_failed_grasp=1)
    assert counts("N30 F20", "N29 F21") == only()  # within T of the failure: on time


def test_unsustained_successful_pick():
    assert counts("N20 P30", "N20 P5 N25") == only(unsustained_successful_pick=1)


def test_pick_that_flickers_then_settles_is_sustained():
    assert counts("N20 P30", "N20 P2 N1 P2 N2 P23") == only()


def test_pick_that_flickers_and_fades_is_unsustained():
    assert counts("N20 P30", "N20 P3 N2 P1 N2 P1 N2 P1 N18") == only(unsustained_successful_pick=1)


def test_short_revert_is_not_unsustained():
    assert counts("N20 P30", "N20 P10 N3 P17") == only()


def test_revert_at_the_end_shorter_than_revert_is_not_unsustained():
    assert counts("N20 P30", "N20 P27 N3") == only()


def test_revert_to_slip_is_unsustained_and_a_false_slip():
    assert counts("N20 P30", "N20 P5 S25") == only(unsustained_successful_pick=1, false_slip=1)


def test_held_trial_pick_near_the_end_is_within_tolerance():
    # no separation, no failure: attached throughout; a pick in the last T samples is
    # not counted as false (it could be the separation, labelled a moment late)
    assert counts("N30", "N29 P1") == only()
    assert counts("N30", "N10 P5 N15") == only(false_successful_pick=1)


def test_marks_locate_each_event():
    y, p = seq("N10 S5 N5 P20"), seq("N20 P3 N17")
    events = trial_events(y, p, CLASSES, CFG)
    assert events.counts == only(missed_slip=1, unsustained_successful_pick=1)
    assert events.marks == [("missed_slip", 10), ("unsustained_successful_pick", 23)]


def test_count_events_sums_trials_and_says_out_of_what():
    parts = [("N10 S5 F20", "N15 F20"), ("N20 P20", "N40"), ("N30", "N30")]
    y = np.concatenate([seq(a) for a, _ in parts])
    p = np.concatenate([seq(b) for _, b in parts])
    groups = np.concatenate([np.full(len(seq(a)), f"t{i}") for i, (a, _) in enumerate(parts)])
    result = count_events(y, p, groups, CLASSES, CFG)
    assert result["counts"] == only(missed_slip=1, missed_successful_pick=1)
    assert result["out_of"] == {
        "trials": 3,
        "slip_intervals": 1,
        "successful_pick": 1,
        "failed_grasp": 1,
        "held": 1,
    }
    assert [t.trial_id for t in result["trials"]] == ["t0", "t1", "t2"]


def test_episodes_join_gaps_and_drop_short_runs():
    mask = seq("N2 S1 N1 S1 N5 S1 N5 S3") == 1
    assert episodes(mask, gap=3) == [(2, 5), (10, 11), (16, 19)]
    assert episodes(mask, gap=3, min_len=3) == [(2, 5), (16, 19)]


def test_labels_and_predictions_of_different_length_are_refused():
    with pytest.raises(AnalysisError, match="differ in length"):
        trial_events(seq("N10"), seq("N9"), CLASSES, CFG)
