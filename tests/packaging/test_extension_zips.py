"""The extension zips in build/extension (from `make extension`) are right.

Skipped when none were built (`make test` never downloads wheels) or when they were built
from another manifest (an edit since). Otherwise this applies the build's own check to
each (tools/build_extension.py `check_zip`), all but the file-for-file comparison with the
checkout, which any later edit would make stale.
"""

import tomllib
import zipfile

import pytest

from tools import build_extension as build

ZIPS = sorted(build.OUT.glob("*.zip"))


def _current(path):
    with zipfile.ZipFile(path) as archive:
        return build.built_from_this_manifest(tomllib.loads(archive.read(build.MANIFEST).decode()))


if not ZIPS:
    pytestmark = pytest.mark.skip(reason="no zips in build/extension: `make extension` builds and checks them")
elif not all(_current(path) for path in ZIPS):
    pytestmark = pytest.mark.skip(reason="the zips in build/extension predate blender_manifest.toml: "
                                         "`make extension` rebuilds them")


def test_one_zip_per_platform():
    assert sorted(path.name for path in ZIPS) == sorted(build.zip_name(p) for p in build.PLATFORMS)


@pytest.mark.parametrize("platform", build.PLATFORMS)
def test_zip_has_its_platforms_wheels_and_no_dev_files(platform):
    path = build.OUT / build.zip_name(platform)
    assert path.exists(), f"{path.name} missing from build/extension: run `make extension`"
    assert build.check_zip(path, platform, build.find_blender_ext()) == []
