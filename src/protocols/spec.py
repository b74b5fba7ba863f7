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
    ),
}


def get_protocol(name: str) -> TrialSpec:
    """The protocol called `name`; a ConfigError lists the known ones otherwise."""
    try:
        return PROTOCOLS[name]
    except KeyError:
        known = ", ".join(sorted(PROTOCOLS))
        raise ConfigError(f"unknown protocol {name!r}; known protocols: {known}") from None
