"""What a device records, declared before it connects."""

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Feature:
    """One recorded quantity: its message field, type, shape and unit.

    The same declaration names the MCAP channel's fields and the dataset columns, so the
    two can never disagree.
    """

    name: str
    dtype: str
    shape: tuple[int, ...] = ()
    unit: str = ""
    description: str = ""

    def as_dict(self) -> dict:
        return asdict(self)
