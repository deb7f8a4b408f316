"""The extension zips in build/extension (from `make extension`) are right.

Skipped when none were built (`make test` never downloads wheels) or when they were built
from another manifest (an edit since). Otherwise this applies the build's own check to
each (tools/build_extension.py `check_zip`), all but the file-for-file comparison with the
checkout, which any later edit would make stale; but each zip's compiled kernel must be the
library in flap_addon/flight/kernel byte for byte (`make test` rebuilds that first, so a zip
from before a change to the kernel fails here: `make extension`).
"""

import tomllib
import zipfile

import pytest

from flap_addon.flight.compiled_aero import library_path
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


@pytest.mark.parametrize("platform", build.PLATFORMS)
def test_zip_holds_its_own_platforms_kernel_as_built(platform):
    with zipfile.ZipFile(build.OUT / build.zip_name(platform)) as archive:
        kernels = {name: build.sha256(archive.read(name)) for name in build.zipped_kernels(archive.namelist())}
    assert kernels == {build.kernel_member(platform): build.file_sha256(library_path(platform))}


WITHOUT, WITH_ANOTHER = "without its own kernel", "with another platform's kernel too"


@pytest.mark.parametrize("change", [WITHOUT, WITH_ANOTHER])
def test_check_zip_refuses_a_zip_without_its_kernel_or_with_anothers(change, tmp_path):
    platform, other = "windows-x64", "linux-x64"
    built = build.OUT / build.zip_name(platform)
    doctored = tmp_path / built.name
    own = build.kernel_member(platform)
    with zipfile.ZipFile(built) as source, zipfile.ZipFile(doctored, "w") as copy:
        for info in source.infolist():
            if not (change == WITHOUT and info.filename == own):
                copy.writestr(info, source.read(info))
        if change == WITH_ANOTHER:
            copy.write(library_path(other), build.kernel_member(other))
    kernels = [] if change == WITHOUT else sorted([own, build.kernel_member(other)])
    assert build.check_zip(doctored, platform, build.find_blender_ext()) == [
        f"compiled kernels in the zip {kernels}, expected [{own!r}]"]
