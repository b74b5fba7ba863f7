"""What each protocol does with the string, and whether a release belongs to it."""

from dataclasses import dataclass

from rig.errors import ConfigError


@dataclass(frozen=True)
class TrialSpec:
    """One protocol's trial plan."""

    name: str
    summary: str
    string_on_magnet: bool  # the string hangs from the release magnet, not a fixed point
    release_allowed: bool
    # what a person does at the real rig each trial; the simulated operator does it in sim
    operator_steps: tuple[str, ...] = ("seat the tomato",)

    @property
    def needs_person(self) -> bool:
        """Whether the real rig needs someone at the console for this protocol."""
        return bool(self.operator_steps)


PROTOCOLS = {
    "slip": TrialSpec(
        "slip",
        "string on the fixed point: the pull makes the fruit slip and, mostly, fail",
        string_on_magnet=False,
        release_allowed=False,
    ),
    "pick": TrialSpec(
        "pick",
        "string on the release magnet: the operator releases when tension is high",
        string_on_magnet=True,
        release_allowed=True,
        operator_steps=("seat the tomato", "fire the release"),
    ),
}


def get_protocol(name: str) -> TrialSpec:
    """The protocol called `name`; a ConfigError lists the known ones otherwise."""
    try:
        return PROTOCOLS[name]
    except KeyError:
        known = ", ".join(sorted(PROTOCOLS))
        raise ConfigError(f"unknown protocol {name!r}; known protocols: {known}") from None
