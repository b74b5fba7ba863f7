"""Markdown tables laid out as the paper's: its rows and columns, cell by cell.

Markdown has no merged cells: a heading that spans columns in the paper is written in
the first of them and the others are left empty.
"""

from analysis import figures
from analysis.events import EVENT_LABELS, EVENTS
from analysis.paper import (
    PAPER_ABLATION,
    PAPER_EVENTS,
    PAPER_TRIALS,
    WITHIN_POINTS,
    paper_events,
    paper_f1,
)
from analysis.sensors import BASELINE, sensor_set

MODEL_NAMES = {"rf": "Random Forest", "lstm": "LSTM"}
ABLATION_LABELS = {
    "imu": "IMU",
    "ir": "IR",
    "tension": "Tension",
    "tactile": "Tactile",
    "camera_com": "COM",
    "camera_regions": "Regions",
    "camera_pixels": "Pixel",
    "camera_pca": "PCA",
}


def pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.0f}%"


def pair(rf, lstm, fmt=str) -> str:
    """A cell as the paper writes it: the forest's figure, the LSTM's in brackets."""
    if rf is None and lstm is None:
        return "–"
    if lstm is None:
        return fmt(rf)
    if rf is None:
        return f"({fmt(lstm)})"
    return f"{fmt(rf)} ({fmt(lstm)})"


def table(rows: list[list[str]]) -> str:
    """A Markdown table; the first row is its header."""
    width = max(len(r) for r in rows)
    rows = [r + [""] * (width - len(r)) for r in rows]
    lines = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * width]
    lines += ["| " + " | ".join(r) + " |" for r in rows[1:]]
    return "\n".join(lines)


def bold(s: str) -> str:
    return f"**{s}**" if s else ""


def state_names(classes: list[str]) -> list[str]:
    return [figures.NAMES.get(c, c) for c in classes]


def scores_table(blocks: list[tuple[str, dict]], classes: list[str]) -> str:
    """The paper's validation table: per state, precision / recall / F1 per model block."""
    head = [""]
    for title, _ in blocks:
        head += [bold(title), "", ""]
    sub = [bold("State")] + [bold(x) for _ in blocks for x in ("Precision", "Recall", "F1-Score")]
    rows = [head, sub]
    for c, name in zip(classes, state_names(classes), strict=True):
        row = [bold(name)]
        for _, m in blocks:
            s = m["per_class"][c]
            row += [pct(s["precision"]), pct(s["recall"]), pct(s["f1"])]
        rows.append(row)
    return table(rows)


def events_table(columns: list[tuple[str, dict]]) -> str:
    """Event counts, one column per (title, events summary), with what they are out of."""
    rows = [[""] + [bold(t) for t, _ in columns]]
    for ev in EVENTS:
        rows.append([bold(EVENT_LABELS[ev])] + [str(e["counts"][ev]) for _, e in columns])
    rows.append(["*out of*"] + [_out_of(e) for _, e in columns])
    return table(rows)


def _out_of(events: dict) -> str:
    o = events["out_of"]
    return (
        f"{o['trials']} trials: {o['failed_grasp']} failed, {o['successful_pick']} picked, "
        f"{o['slip_intervals']} slips"
    )


def ablation_table(result: dict) -> str:
    """The paper's ablation table: F1 per state, sensors in blocks of four, RF (LSTM)."""
    classes = result["classes"]
    sensors = result["sensors"]
    rows = [["", bold("F1-Score"), "", "", ""]]
    for block in (
        sensors[:4],
        sensors[4:8],
        *[sensors[i : i + 4] for i in range(8, len(sensors), 4)],
    ):
        if not block:
            continue
        rows.append([""] + [bold(ABLATION_LABELS.get(s, sensor_set(s).label)) for s in block])
        for c, name in zip(classes, state_names(classes), strict=True):
            cells = []
            for s in block:
                r = result["results"][s]
                rf = r.get("rf", {}).get("per_class", {}).get(c, {}).get("f1")
                lstm = r.get("lstm", {}).get("per_class", {}).get(c, {}).get("f1")
                cells.append(pair(rf, lstm, pct))
            rows.append([bold(name)] + cells)
    return table(rows)


def ablation_beside_paper(result: dict) -> tuple[str, dict[str, tuple[int, int]]]:
    """Each model's ablation cells as `this (paper)`, bold within WITHIN_POINTS of the
    paper's validation F1, and per model how many of the cells the paper gives are."""
    classes = result["classes"]
    sensors = [s for s in result["sensors"] if s in PAPER_ABLATION]
    parts, tally = [], {}
    for kind in result["models"]:
        within = total = 0
        rows = [["", bold(MODEL_NAMES[kind]), "", "", ""]]
        for block in (sensors[:4], sensors[4:]):
            if not block:
                continue
            rows.append([""] + [bold(ABLATION_LABELS[s]) for s in block])
            for c, name in zip(classes, state_names(classes), strict=True):
                cells = []
                for s in block:
                    paper = paper_f1(s, kind, c)
                    f1 = result["results"][s][kind]["per_class"].get(c, {}).get("f1")
                    if paper is None:
                        cells.append("–" if f1 is None else f"{100 * f1:.0f}")
                        continue
                    total += 1
                    if f1 is None:
                        cells.append(f"– ({paper})")
                        continue
                    close = abs(100 * f1 - paper) <= WITHIN_POINTS
                    within += close
                    cell = f"{100 * f1:.0f} ({paper})"
                    cells.append(bold(cell) if close else cell)
                rows.append([bold(name)] + cells)
        tally[kind] = (within, total)
        parts += [
            table(rows),
            "",
            f"{MODEL_NAMES[kind]}: {within} of {total} cells within ±{WITHIN_POINTS} points "
            "of the paper's.",
            "",
        ]
    return "\n".join(parts).rstrip("\n"), tally


def _split_info(result: dict, split: str) -> str:
    o = result["dataset"]["splits"].get(split, {}).get("outcomes", {})
    return f"{o.get('failed_grasp', 0)} Failed Grasp/{o.get('successful_pick', 0)} Successful Pick"


def combos_table(result: dict, test: str = "test", plant: str = "plant") -> str:
    """The paper's results table: events per combination × (testing, plant), RF (LSTM)."""
    has_plant = plant in result["splits"]
    info = f"Testing: {_split_info(result, test)} - Real Plant Data: " + (
        _split_info(result, plant) if has_plant else "none in this dataset"
    )
    rows = [[bold("Data Set Information:"), bold(info), "", "", "", "", ""]]
    keys = result["combinations"]
    for i in range(0, len(keys), 3):
        block = keys[i : i + 3]
        head = [""]
        for k in block:
            label = result["labels"][k]
            head += [bold(("Baseline " if k == BASELINE.key else "") + label), ""]
        rows.append(head)
        rows.append([""] + [bold(x) for _ in block for x in ("Testing Data", "Plant Data")])
        for ev in EVENTS:
            row = [bold(EVENT_LABELS[ev])]
            for k in block:
                for split in (test, plant):
                    row.append(_event_cell(result["results"][k], split, ev))
            rows.append(row)
    return table(rows)


def combos_beside_paper(result: dict, test: str = "test", plant: str = "plant") -> str:
    """The events of each of the paper's combinations beside its counts, RF (LSTM) both."""
    splits = [s for s in (test, plant) if s in result["splits"]]
    keys = [k for k in result["combinations"] if k in PAPER_EVENTS]
    if not keys or not splits:
        return ""
    head = [bold("Combination"), bold("Event")]
    for split in splits:
        head += [bold(f"{split}: this"), bold(f"{split}: paper")]
    rows = [head]
    for k in keys:
        for ev in EVENTS:
            row = [result["labels"][k], EVENT_LABELS[ev]]
            for split in splits:
                paper = paper_events(k, ev, "test" if split == test else "plant")
                row += [_event_cell(result["results"][k], split, ev), pair(*paper or (None, None))]
            rows.append(row)
    counted = "; ".join(
        f"{split}: this {_split_info(result, split)}, the paper's "
        f"{PAPER_TRIALS['test' if split == test else 'plant']}"
        for split in splits
    )
    return table(rows) + f"\n\nOut of: {counted}."


def _event_cell(res: dict, split: str, ev: str) -> str:
    def get(kind):
        s = res.get(kind, {}).get("splits", {}).get(split)
        return None if s is None else s["events"]["counts"][ev]

    if all(get(k) is None for k in ("rf", "lstm")):
        return "n/a"
    return pair(get("rf"), get("lstm"))


def f1_table(result: dict, split: str) -> str:
    """Per-class F1 of every combination on one split, RF (LSTM)."""
    classes = result["classes"]
    rows = [[bold("Combination")] + [bold(n) for n in state_names(classes)] + [bold("Macro F1")]]
    for k in result["combinations"]:
        res = result["results"][k]
        rows.append(
            [result["labels"][k]]
            + [pair(_f1(res, "rf", split, c), _f1(res, "lstm", split, c), pct) for c in classes]
            + [pair(_f1(res, "rf", split), _f1(res, "lstm", split), pct)]
        )
    return table(rows)


def _f1(res: dict, kind: str, split: str, c: str | None = None) -> float | None:
    s = res.get(kind, {}).get("splits", {}).get(split)
    if s is None:
        return None
    m = s["metrics"]
    return m["macro_f1"] if c is None else m["per_class"][c]["f1"]
