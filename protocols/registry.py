"""Protocols are found through the `rig.protocols` entry-point group, the suite's own too.

A package registers a protocol in its `pyproject.toml`:

    [project.entry-points."rig.protocols"]
    regrasp = "my_lab_protocols.regrasp:REGRASP"

where `REGRASP` is a `TrialSpec` whose `name` is the entry point's name. Nothing is
registered by importing a module: the list is what the installed packages declare.
"""

from dataclasses import dataclass
from importlib import metadata

from protocols.spec import TrialSpec
from rig.errors import ConfigError

GROUP = "rig.protocols"


@dataclass(frozen=True)
class RegisteredProtocol:
    """A protocol and where it came from, as `session.json` records it."""

    spec: TrialSpec
    distribution: str  # the package that registered it
    version: str  # that package's version
    entry_point: str  # module:attribute

    @property
    def name(self) -> str:
        return self.spec.name


@dataclass(frozen=True)
class Registry:
    """Every protocol that loaded, by name, and one line per entry point that did not."""

    protocols: dict[str, RegisteredProtocol]
    problems: tuple[str, ...]

    def get(self, name: str) -> RegisteredProtocol:
        """The protocol called `name`; a ConfigError says which exist (or why it failed)."""
        found = self.protocols.get(name)
        if found is not None:
            return found
        failed = [p for p in self.problems if p.startswith(f"protocol {name!r} ")]
        if failed:
            raise ConfigError(failed[0])
        known = ", ".join(sorted(self.protocols)) or "none (is the suite installed?)"
        raise ConfigError(f"unknown protocol {name!r}; known protocols: {known}")


def load_registry() -> Registry:
    """Load every entry point of the `rig.protocols` group of the installed packages."""
    protocols: dict[str, RegisteredProtocol] = {}
    problems = []
    for ep in sorted(metadata.entry_points(group=GROUP), key=lambda e: (e.name, e.value)):
        dist = ep.dist.name if ep.dist is not None else "an unknown package"
        version = ep.dist.version if ep.dist is not None else "unknown"
        where = f"protocol {ep.name!r} of {dist} ({ep.value})"
        try:
            spec = ep.load()
        except Exception as e:  # noqa: BLE001 - a lab's broken package must not hide the others
            problems.append(f"{where} failed to load: {type(e).__name__}: {e}")
            continue
        if not isinstance(spec, TrialSpec):
            problems.append(f"{where} is a {type(spec).__name__}, not a protocols.TrialSpec")
        elif spec.name != ep.name:
            problems.append(f"{where} names its spec {spec.name!r}; the two names must agree")
        elif ep.name in protocols:
            other = protocols[ep.name]
            problems.append(
                f"{where} is registered twice; {other.distribution} ({other.entry_point}) "
                "keeps the name: uninstall or rename one of them"
            )
        else:
            protocols[ep.name] = RegisteredProtocol(spec, dist, version, ep.value)
    return Registry(protocols, tuple(problems))


def get_protocol(name: str) -> RegisteredProtocol:
    """The installed protocol called `name`."""
    return load_registry().get(name)
