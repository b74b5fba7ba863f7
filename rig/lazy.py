"""Package exports that import their module on first use.

A package's `__init__` that imports its submodules makes `import datasets.commands` pay
for pandas, and `import analysis.commands` for scikit-learn, before `rig --help` can
answer. With these, `import analysis` is free and `analysis.fit` imports
`analysis.train` the first time it is read (PEP 562's module `__getattr__`).
"""

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(
    package: str, modules: Mapping[str, tuple[str, ...]]
) -> tuple[Callable[[str], Any], list[str]]:
    """`__getattr__` and `__all__` for `package`, whose `modules` export those names.

    `modules` maps a submodule (relative to the package) to the names it exports.
    """
    where = {name: f"{package}.{module}" for module, names in modules.items() for name in names}

    def __getattr__(name: str) -> Any:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module), name)

    return __getattr__, sorted(where)
