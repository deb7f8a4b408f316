"""The test suite inside the real Blender program (STYLE.md item 10).

    blender -b --factory-startup --python tests/run.py -- [pytest arguments]

Blender runs this file as its startup script; it calls `pytest.main` with the arguments
after `--` and exits Blender with pytest's exit code. Blender's Python has no pytest of
its own: it is taken from the directory in FLAP_BLENDER_PYTEST (default
build/blender-pytest, where `make test-blender` installs pytest for Python 3.13 with
`pip install --target`). Run from the checkout, so pytest finds pyproject.toml.

Flap is tested as the user installed it when `bl_ext.user_default.flap` is installed
(tests/blender/conftest.py); `make test-blender` installs the built zip first.
"""

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main():
    pytest_dir = Path(os.environ.get("FLAP_BLENDER_PYTEST", ROOT / "build" / "blender-pytest"))
    if not (pytest_dir / "pytest").is_dir():
        print(f"tests/run.py: no pytest in {pytest_dir} (set FLAP_BLENDER_PYTEST)", file=sys.stderr)
        return 4
    sys.path.insert(0, str(pytest_dir))
    # Child processes that tests start with sys.executable (the engine's command line) are
    # a plain Python: they get pytest and the MuJoCo that Blender unpacked from Flap's
    # wheel (its extensions' site-packages) by PYTHONPATH, as Blender's Python has them.
    import bpy
    import pytest

    wheels = Path(bpy.utils.user_resource("EXTENSIONS"), ".local", "lib",
                  "python{}.{}".format(*sys.version_info[:2]), "site-packages")
    paths = [str(pytest_dir), str(wheels), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
    os.environ["PYTHONPATH"] = os.pathsep.join(paths)

    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    os.chdir(ROOT)
    sys.argv = [str(Path(__file__))] + args
    return int(pytest.main(args))


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    # sys.exit() from a --python script ends Blender with that code, in -b and in the UI.
    sys.exit(code)
