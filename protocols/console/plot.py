"""A few rows of bars in one colour: a live trace that costs little to draw.

Textual's Sparkline blends a colour for every cell, which at 20 redraws a second costs
more than the rest of the console together; one style per row does the same job.
"""

from rich.text import Text
from textual.widget import Widget

BARS = "▁▂▃▄▅▆▇█"


def bar_rows(values: list[float], width: int, height: int) -> list[str]:
    """`height` strings of `width` bar characters, top row first, scaled min to max."""
    if width <= 0 or height <= 0:
        return []
    if not values:
        return [" " * width] * (height - 1) + ["▁" * width]
    n = len(values)
    if n > width:  # the largest of each stretch: peaks stay visible
        values = [max(values[i * n // width : (i + 1) * n // width]) for i in range(width)]
    low, high = min(values), max(values)
    extent = (high - low) or 1.0
    top = 8 * height
    levels = [1 + int((v - low) / extent * (top - 1)) for v in values]
    rows = []
    for row in range(height - 1, -1, -1):
        base = 8 * row
        rows.append(
            "".join(
                " " if lv <= base else "█" if lv >= base + 8 else BARS[lv - base - 1]
                for lv in levels
            ).ljust(width)
        )
    return rows


class TracePlot(Widget):
    """The last few seconds of one trace, redrawn from the console's timer."""

    DEFAULT_CSS = "TracePlot { height: 3; width: 1fr; }"

    def __init__(self, colour: str, id: str) -> None:
        super().__init__(id=id)
        self.colour = colour
        self.values: list[float] = []

    def show(self, values: list[float]) -> None:
        self.values = values
        self.refresh()

    def render(self) -> Text:
        rows = bar_rows(self.values, self.size.width, self.size.height)
        return Text("\n".join(rows), style=self.colour, no_wrap=True, overflow="crop")
