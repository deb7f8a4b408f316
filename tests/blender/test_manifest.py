"""blender_manifest.toml is valid for Blender's own extension tool, and builds a clean zip."""

import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import bpy
import pytest

ROOT = Path(__file__).resolve().parents[2]
MANIFEST = tomllib.loads((ROOT / "blender_manifest.toml").read_text(encoding="utf-8"))
# Blender's extension command line (`blender --command extension`), shipped with bpy;
# a plain Python script that runs without Blender.
BLENDER_EXT = Path(bpy.utils.system_resource("SCRIPTS"), "addons_core/bl_pkg/cli/blender_ext.py")


def blender_ext(*args):
    result = subprocess.run(
        [sys.executable, str(BLENDER_EXT), *args], cwd=ROOT, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout


@pytest.fixture(scope="module")
def built_zip(tmp_path_factory):
    out = tmp_path_factory.mktemp("build")
    blender_ext("build", "--source-dir", str(ROOT), "--output-dir", str(out))
    (path,) = out.glob("*.zip")
    return path


def test_source_validates():
    blender_ext("validate", str(ROOT))


def test_built_zip_validates(built_zip):
    blender_ext("validate", str(built_zip))


def test_built_zip_holds_the_extension_and_no_dev_files(built_zip):
    names = zipfile.ZipFile(built_zip).namelist()
    for required in ("__init__.py", "blender_manifest.toml", "flap_addon/__init__.py"):
        assert required in names
    for dev_path in ("tests/", "tools/", ".venv/", ".ci/", ".git/", ".pytest_cache/", "out/", ".gitignore",
                     "Makefile", "requirements.txt", "pyproject.toml"):
        assert [name for name in names if name.startswith(dev_path)] == []
    assert "presets/paper.json" in names


def test_identity_and_blender_version():
    assert MANIFEST["id"] == "flap"
    assert MANIFEST["blender_version_min"] == "4.2.0"


def test_license_is_gpl_compatible():
    # Code that imports bpy is bound by Blender's GPL.
    licenses = set(MANIFEST["license"])
    assert licenses and licenses <= {"SPDX:GPL-2.0-or-later", "SPDX:GPL-3.0-or-later"}


def test_every_permission_says_why():
    for permission, reason in MANIFEST.get("permissions", {}).items():
        assert isinstance(reason, str) and reason.strip(), permission
