"""The rig's Foxglove layout: the sensor traces, the load cell, the camera, the arm, events.

Built with foxglove-sdk's typed layout classes, written to `docs/foxglove/rig-layout.json`
(`python -m acquisition.live_layout docs/foxglove/rig-layout.json`), and opened in
Foxglove beside a live view (`rig run --live`) or a trial file. Every message path names
a field of the recorded schemas (tests check it).
"""

import json
import sys
from pathlib import Path

# (title, [(message path, label)]) of each plot, top to bottom
PLOTS = (
    ("Tension, IR, tactile (counts)", [
        ("/board.tension", "tension"), ("/board.ir", "IR"), ("/board.tactile", "tactile"),
    ]),
    ("Load cell (N)", [("/loadcell.force_n", "force")]),
    ("Finger IMU acceleration (m/s²)", [
        ("/board.accel[0][0]", "x"), ("/board.accel[0][1]", "y"), ("/board.accel[0][2]", "z"),
    ]),
    ("Arm TCP position (mm)", [
        ("/arm/state.pose[0]", "x"), ("/arm/state.pose[1]", "y"), ("/arm/state.pose[2]", "z"),
    ]),
)  # fmt: skip
STATES = (("/events.kind", "events"), ("/sim/truth.state", "true grasp state (simulation)"))
IMAGE_TOPIC = "/camera/image"
EVENTS_TOPIC = "/events"
WINDOW_S = 10.0  # the plots' sliding window


def rig_layout():
    """The layout as a `foxglove.layouts.Layout`."""
    import foxglove.layouts as fl

    def plot(title, paths):
        series = [fl.PlotSeries(value=p, label=label) for p, label in paths]
        config = fl.PlotConfig(paths=series, following_view_width=WINDOW_S, show_legend=True)
        return fl.PlotPanel(title=title, config=config)

    plots = fl.SplitContainer(
        direction="column",
        items=[fl.SplitItem(content=plot(title, paths)) for title, paths in PLOTS],
    )
    states = fl.StateTransitionsPanel(
        title="Events and grasp state",
        config=fl.StateTransitionsConfig(
            paths=[fl.StateTransitionsSeries(value=p, label=label) for p, label in STATES],
            x_axis_range=WINDOW_S,
        ),
    )
    image = fl.ImagePanel(
        title="Gripper camera",
        config=fl.ImageConfig(image_mode=fl.ImageModeConfig(image_topic=IMAGE_TOPIC)),
    )
    events = fl.RawMessagesPanel(
        title="Last event", config=fl.RawMessagesConfig(topic_path=EVENTS_TOPIC, expansion="all")
    )
    right = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(proportion=3, content=image),
            fl.SplitItem(proportion=1, content=states),
            fl.SplitItem(proportion=1, content=events),
        ],
    )
    halves = [fl.SplitItem(proportion=3, content=plots), fl.SplitItem(proportion=2, content=right)]
    return fl.Layout(content=fl.SplitContainer(direction="row", items=halves))


def layout_json() -> str:
    """The layout file's text: the SDK's JSON, indented."""
    return json.dumps(json.loads(rig_layout().to_json()), indent=2, ensure_ascii=False) + "\n"


def message_paths() -> list[str]:
    """Every message path the layout reads, `/topic.field…` or a bare topic."""
    return [p for _, paths in PLOTS for p, _ in paths] + [p for p, _ in STATES] + [
        IMAGE_TOPIC,
        EVENTS_TOPIC,
    ]


if __name__ == "__main__":
    Path(sys.argv[1]).write_text(layout_json(), encoding="utf-8")
