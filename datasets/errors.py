"""Errors of the datasets package; all are `RigError`s, so the CLI exits 2 with one line."""

from rig.errors import RigError


class DatasetError(RigError):
    """A dataset cannot be built or loaded as asked."""


class LabelError(DatasetError):
    """A label file is missing, unreadable, or would overwrite a person's labels."""


class BadInputError(DatasetError):
    """Some trials cannot go into a dataset; `problems` names each one, one line apiece."""

    def __init__(self, problems: list[str], hint: str = "") -> None:
        lines = "\n".join(f"  {p}" for p in problems)
        text = f"{len(problems)} trial(s) cannot be used:\n{lines}"
        super().__init__(f"{text}\n{hint}" if hint else text)
        self.problems = list(problems)
        self.listing = text
        self.problems = problems
