"""Enable Flap in the PyPI `bpy` module the way Blender enables an installed extension.

Blender imports an installed extension as `bl_ext.<repo>.<id>` from a local extension
repository, so relative imports, `__package__` and the manifest are exercised exactly as
for a user. We make such a repository in a temporary directory holding one symlink,
`flap`, to this checkout. Used by tests/blender/conftest.py and tools/demo.py.
"""

import os
import tempfile
from pathlib import Path

import addon_utils  # after bpy: importing bpy puts Blender's modules on sys.path
import bpy

REPO_MODULE = "flap_dev"
MODULE = f"bl_ext.{REPO_MODULE}.flap"
ROOT = Path(__file__).resolve().parent.parent

_repo_dir = None  # kept alive for the process: its finalizer removes the directory


def in_bpy_module() -> bool:
    """The PyPI `bpy` module (a Python that imports bpy), not the Blender program.

    `bpy.app.module` says so where Blender has it (4.4 and newer; a feature, not a version
    number); the 4.2 module lacks it, and is told by having no Blender binary to start.
    """
    return bool(getattr(bpy.app, "module", not bpy.app.binary_path))


def _reporting(function, *args, **kwargs):
    """Call an addon_utils function and raise the first error it reports.

    addon_utils passes errors to `handle_error` (by default: print and carry on) inside
    its `except`, then cleans up: drops the half-imported module and the preference entry.
    Raising right there would skip that cleanup, so the error is kept and raised after it:
    the same exception object, with its original traceback.
    """
    errors = []
    result = function(*args, handle_error=errors.append, **kwargs)
    if errors:
        raise errors[0]
    return result


def _ensure_repo():
    repos = bpy.context.preferences.extensions.repos
    for repo in repos:
        if repo.module == REPO_MODULE:
            return repo
    global _repo_dir
    _repo_dir = tempfile.TemporaryDirectory(prefix="flap_dev_")
    os.symlink(ROOT, os.path.join(_repo_dir.name, "flap"), target_is_directory=True)
    return repos.new(
        name=REPO_MODULE,
        module=REPO_MODULE,
        custom_directory=_repo_dir.name,
        source="USER",
    )


def enable_module(module: str) -> str:
    """Enable an add-on or extension module unless it is on; errors raised, never swallowed."""
    if not addon_utils.check(module)[1]:
        if _reporting(addon_utils.enable, module, default_set=True) is None:
            raise RuntimeError(f"addon_utils.enable({module!r}) failed without an exception")
    return module


def disable_module(module: str) -> None:
    """Disable it (its `unregister()` runs); errors in it are raised, not printed."""
    _reporting(addon_utils.disable, module, default_set=True)


def enable_extension() -> str:
    """Enable Flap as `bl_ext.flap_dev.flap` and return that module name.

    Idempotent: a second call finds the repository and the enabled add-on and does nothing.
    """
    _ensure_repo()
    return enable_module(MODULE)


def disable_extension():
    """Disable Flap; the repository stays, so `enable_extension()` can enable it again."""
    disable_module(MODULE)
