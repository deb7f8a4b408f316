"""The engine never imports Blender, so it runs in a child process, on a farm and here."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ENGINE = ROOT / "flap_addon"
BLENDER_MODULES = {"bpy", "bmesh", "mathutils", "addon_utils", "bpy_extras"}


def _imported_modules(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            yield node.module


@pytest.mark.parametrize(
    "path", sorted(ENGINE.rglob("*.py")), ids=lambda path: str(path.relative_to(ROOT))
)
def test_source_imports_no_blender_module(path):
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    imported = {name.partition(".")[0] for name in _imported_modules(tree)}
    assert imported & BLENDER_MODULES == set()


IMPORT_ALL = f"""
import importlib, pkgutil, sys
import flap_addon
for module in pkgutil.walk_packages(flap_addon.__path__, "flap_addon."):
    if not module.name.endswith(".__main__"):  # running it would start the command line
        importlib.import_module(module.name)
loaded = {sorted(BLENDER_MODULES)!r} & sys.modules.keys()
assert not loaded, f"the engine imported {{sorted(loaded)}}"
"""


def test_importing_every_engine_module_loads_no_bpy():
    result = subprocess.run(
        [sys.executable, "-c", IMPORT_ALL], cwd=ROOT, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr


ENGINE_TESTS_WITHOUT_BLENDER = f"""
import sys
class NoBlender:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in {sorted(BLENDER_MODULES)!r}:
            raise ImportError(f"{{name}} is blocked: engine tests run without Blender")
sys.meta_path.insert(0, NoBlender())
import pytest
sys.exit(pytest.main(["tests/engine", "-q", "-p", "no:cacheprovider",
                      "--deselect", "tests/engine/test_engine_is_bpy_free.py::test_engine_tests_pass_without_blender"]))
"""


def test_engine_tests_pass_without_blender():
    """The engine suite where bpy cannot be imported (pytest also imports the root __init__.py)."""
    result = subprocess.run(
        [sys.executable, "-c", ENGINE_TESTS_WITHOUT_BLENDER], cwd=ROOT, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
