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


# Installed first in a fresh interpreter: an import of a Blender module fails there.
WITHOUT_BLENDER = f"""
import sys
class NoBlender:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in {sorted(BLENDER_MODULES)!r}:
            raise ImportError(f"{{name}} is blocked: the engine runs without Blender")
sys.meta_path.insert(0, NoBlender())
"""

IMPORT_ALL = WITHOUT_BLENDER + """
import importlib, importlib.util, pkgutil, sys
from pathlib import Path
import pytest
import flap_addon
for module in pkgutil.walk_packages(flap_addon.__path__, "flap_addon."):
    if not module.name.endswith(".__main__"):  # running it would start the command line
        importlib.import_module(module.name)
for path in sorted(Path("tests/engine").glob("test_*.py")):
    spec = importlib.util.spec_from_file_location(f"engine_tests.{path.stem}", path)
    try:
        spec.loader.exec_module(importlib.util.module_from_spec(spec))
    except pytest.skip.Exception:  # skipped whole where its extra is not installed (Ray: test_farm*.py)
        pass
"""

# One test per engine package, run where Blender cannot be imported (pytest also imports
# the repository root's __init__.py, the extension's).
REPRESENTATIVE_TESTS = [
    "tests/engine/test_build.py::test_totals_and_span",  # creature
    "tests/engine/test_flight_physics.py::test_centre_of_mass_falls_at_g_when_the_wings_hold_still",  # flight
    "tests/engine/test_evolution.py::test_failures_are_counted_and_the_run_goes_on",  # evolution
    "tests/engine/test_robustness.py::test_the_other_drag_rule_is_flown_too",  # study
    "tests/engine/test_bake_motion.py::test_the_rig_motion_puts_every_body_where_the_simulation_had_it",  # animation
]
RUN_REPRESENTATIVES = WITHOUT_BLENDER + f"""
import pytest
sys.exit(pytest.main([*{REPRESENTATIVE_TESTS!r}, "-q", "-p", "no:cacheprovider"]))
"""


def _without_blender(script):
    return subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True)


def test_every_engine_module_and_engine_test_module_imports_without_blender():
    result = _without_blender(IMPORT_ALL)
    assert result.returncode == 0, result.stderr[-3000:]


def test_a_test_of_each_engine_package_passes_without_blender():
    """A cheaper proof than the whole engine suite run twice: the imports above, and these."""
    result = _without_blender(RUN_REPRESENTATIVES)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert " skipped" not in result.stdout, result.stdout[-3000:]
