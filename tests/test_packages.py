"""Each package's lazy exports: what type checkers see is what it exports, and each resolves."""

import ast
import importlib
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
LAZY = ("acquisition", "protocols", "datasets", "analysis")


@pytest.mark.parametrize("package", LAZY)
def test_every_export_is_what_type_checkers_see_and_resolves(package):
    tree = ast.parse((ROOT / package / "__init__.py").read_text())
    seen = {
        alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(f"{package}.")
        for alias in node.names
    }
    module = importlib.import_module(package)
    assert seen == set(module.__all__)
    # a submodule of the same name would win over the export once it is imported
    submodules = {m.name for m in pkgutil.iter_modules(module.__path__)}
    assert not submodules & seen
    for name in module.__all__:
        assert getattr(module, name) is not None
    with pytest.raises(AttributeError, match="has no attribute 'nothing_here'"):
        module.nothing_here  # noqa: B018


def test_the_rig_command_imports_no_heavy_library_to_answer_help():
    heavy = "('sklearn', 'pandas', 'torch', 'cv2', 'mcap')"
    probe = f"import sys, rig_suite.cli; print(sorted(m for m in {heavy} if m in sys.modules))"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
