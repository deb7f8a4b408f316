"""The glue uses the engine only through its seams, and the panels use no operator module.

Read from the source (AST), not imported: every import, at the top of a module or inside a
function, resolved to the module it names within the extension.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
GLUE = [ROOT / "__init__.py"] + sorted(path for folder in ("blender", "operators", "panels")
                                       for path in (ROOT / folder).rglob("*.py"))
SEAMS = {"flap_addon", "flap_addon.errors", "flap_addon.rig", "flap_addon.run_record", "flap_addon.presets"}


def imported_modules(path: Path, root: Path = ROOT) -> set[str]:
    """The extension's modules `path` imports, as dotted names from the extension's `root`
    (`from ..flap_addon import rig` in operators/x.py: flap_addon and flap_addon.rig)."""
    package = list(path.relative_to(root).parent.parts)
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.ImportFrom) and node.level:
            assert node.level - 1 <= len(package), f"{path}: an import above the extension's root"
            base = package[:len(package) - (node.level - 1)] + (node.module.split(".") if node.module else [])
            if base:
                found.add(".".join(base))
            if root.joinpath(*base).is_dir():  # from a package: the names may be its modules
                found.update(".".join(base + [alias.name]) for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module.partition(".")[0] == "flap_addon":
            found.add(node.module)  # absolute: not how the extension imports, but still the engine
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name.partition(".")[0] == "flap_addon")
    return found


def glue_id(path: Path) -> str:
    return str(path.relative_to(ROOT))


@pytest.mark.parametrize("path", GLUE, ids=glue_id)
def test_the_glue_imports_only_the_engines_seams(path):
    engine = {name for name in imported_modules(path) if name.partition(".")[0] == "flap_addon"}
    assert engine <= SEAMS, f"{glue_id(path)} imports {sorted(engine - SEAMS)}, behind the seams"


@pytest.mark.parametrize("path", [path for path in GLUE if path.parent.name == "panels"], ids=glue_id)
def test_the_panels_import_no_operator(path):
    operators = {name for name in imported_modules(path) if name.partition(".")[0] == "operators"}
    assert operators == set(), f"{glue_id(path)} imports {sorted(operators)}"


def test_the_check_resolves_imports_as_python_does(tmp_path):
    for package in ("panels", "flap_addon"):
        (tmp_path / package).mkdir()
    sample = tmp_path / "panels" / "sample.py"
    sample.write_text("from ..flap_addon import rig\n"
                      "from .run_summary import summary\n"
                      "def draw():\n"
                      "    from ..flap_addon.flight.controller import genes\n"
                      "    from .. import operators\n", encoding="utf-8")
    assert imported_modules(sample, tmp_path) == {"flap_addon", "flap_addon.rig", "panels.run_summary",
                                                  "flap_addon.flight.controller", "operators"}
