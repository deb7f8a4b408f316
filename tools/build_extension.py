"""Build Flap's extension zips, one per platform, with MuJoCo bundled (`make extension`).

    python tools/build_extension.py [--blender-ext PATH]

1. Wheels. pip downloads `mujoco-core` for Python 3.11 (Blender 4.2-5.0) and 3.13
   (Blender 4.3 on Debian, 5.1+) on each platform into build/wheels/, binary only and
   without dependencies: numpy is never bundled, Blender ships its own. A wheel already
   there with the pinned SHA-256 is reused, so a second build needs no network.
2. Stage. build/stage/PLATFORM/ holds what goes into that platform's zip: the source
   files the manifest's [build] section keeps (from the files git tracks or would
   track: ignored files such as MUJOCO_LOG.TXT stay out), the platform's compiled
   kernel (flap_addon/flight/kernel/flap_aero-PLATFORM.EXT, where compiled_aero looks;
   git ignores it, `make kernel` builds it), wheels/ with its two wheels, and a
   manifest that adds `platforms` (that one) and `wheels` (those two). The repository's
   own manifest lists no wheels, so the checkout stays a valid development extension.
   A stage per platform, because Blender's tool splits only the wheels by platform:
   from one stage every zip would carry all three libraries.
3. Build. Blender's own tool, `blender_ext.py build --split-platforms`, on each stage:
   the zip named for its platform, whose manifest's [build.generated] names that
   platform and its two wheels.
4. Check. Every zip is validated by Blender's tool and its contents are checked
   (`check_zip`); only then do the zips replace those in build/extension/.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import hashlib
import importlib.util
import io
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
import tomllib
import types
import zipfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from flap_addon.flight.compiled_aero import SUFFIXES, library_path  # noqa: E402

BUILD = ROOT / "build"
WHEEL_CACHE = BUILD / "wheels"
STAGE = BUILD / "stage"
OUT = BUILD / "extension"
MANIFEST = "blender_manifest.toml"

MUJOCO = "mujoco-core==4.0.1"


@dataclass(frozen=True)
class Wheel:
    platform: str  # Blender's platform name, as in the manifest's `platforms`
    python: str  # the Python version Blender embeds
    pip_platform: str  # pip download --platform
    filename: str
    sha256: str  # as published on PyPI (pip checks the index's hash on download)


# mujoco-core has no wheel for macOS on Intel (macos-x64), so Flap has no zip for it.
WHEELS = (
    Wheel("linux-x64", "3.11", "manylinux_2_28_x86_64",
          "mujoco_core-4.0.1-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl",
          "be28c0c7587347ef996b4de0487264e9da296282082b092bae211a9163e9aed6"),
    Wheel("linux-x64", "3.13", "manylinux_2_28_x86_64",
          "mujoco_core-4.0.1-cp313-cp313-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl",
          "578c67b41be8a715b488f1f1b6bab13534f11c020d407b9605826f72eed086b3"),
    Wheel("windows-x64", "3.11", "win_amd64",
          "mujoco_core-4.0.1-cp311-cp311-win_amd64.whl",
          "e6bdf0b7a4d7381ff199b0172f192d2a2c79dc31d48dabb8d8121863554a8f8a"),
    Wheel("windows-x64", "3.13", "win_amd64",
          "mujoco_core-4.0.1-cp313-cp313-win_amd64.whl",
          "767f1c1f1f8e0126b7175c06303f630546b512005bb19744690a0bf941dc4855"),
    Wheel("macos-arm64", "3.11", "macosx_11_0_arm64",
          "mujoco_core-4.0.1-cp311-cp311-macosx_11_0_arm64.whl",
          "2a898046fab1961b57b07bc199620d57c695eac19c3b49f6fd906cd29e5cc11f"),
    Wheel("macos-arm64", "3.13", "macosx_11_0_arm64",
          "mujoco_core-4.0.1-cp313-cp313-macosx_11_0_arm64.whl",
          "918f0127ceb56faacb1374ae6bf49f2e426d4cc11a8b98939ccfbbcb9ebab7e8"),
)
PLATFORMS = tuple(dict.fromkeys(wheel.platform for wheel in WHEELS))
PYTHONS = tuple(dict.fromkeys(wheel.python for wheel in WHEELS))

# Files every zip must hold, and what never belongs in one (paths as in the zip).
REQUIRED = ("__init__.py", MANIFEST, "blender/__init__.py", "flap_addon/__init__.py",
            "operators/__init__.py", "panels/__init__.py", "presets/paper.json")
FORBIDDEN_TOP = {"tests", "tools", ".ci", "docs", ".git", ".venv", "build", "out", "dist",
                 ".pytest_cache", "Makefile", "pyproject.toml", ".gitignore", "MUJOCO_LOG.TXT"}


class BuildError(Exception):
    pass


def kernel_member(platform: str) -> str:
    """The platform's compiled kernel library, as a path in the checkout and in its zip:
    where the installed extension's compiled_aero.library_path looks for it."""
    return library_path(platform).resolve().relative_to(ROOT).as_posix()


def zipped_kernels(names: list[str]) -> list[str]:
    """Those of a zip's members that are a compiled kernel library, any platform's, wherever
    in the zip they are."""
    libraries = {library_path(platform).name for platform in SUFFIXES}
    return sorted(name for name in names if name.rsplit("/", 1)[-1] in libraries)


def wheels_of(platform: str) -> list[Wheel]:
    """The platform's two wheels (cp311, cp313)."""
    return [wheel for wheel in WHEELS if wheel.platform == platform]


def wheel_path(wheel: Wheel) -> str:
    """The wheel's path in the zip and in the manifest's `wheels`."""
    return "./wheels/" + wheel.filename


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# --- Blender's extension tool ----------------------------------------------------------

def find_blender_ext() -> Path:
    """blender_ext.py as shipped with the bpy module (Blender's `--command extension`)."""
    purelib = Path(sysconfig.get_paths()["purelib"])
    found = sorted(purelib.glob("bpy/*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        raise BuildError(f"Blender's extension tool not found under {purelib}/bpy: "
                         "run with the project's .venv, or pass --blender-ext PATH")
    return found[-1]


def load_blender_ext(path: Path) -> types.ModuleType:
    """The tool as a module, for its own wheel and path-pattern rules."""
    spec = importlib.util.spec_from_file_location("blender_ext", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_blender_ext(tool: Path, *args: str) -> str:
    result = subprocess.run([sys.executable, str(tool), *args], cwd=ROOT,
                            capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"blender_ext.py {' '.join(args)} failed:\n{result.stdout}{result.stderr}")
    return result.stdout


# --- 1. wheels ---------------------------------------------------------------------------

def fetch_wheel(wheel: Wheel) -> str:
    """build/wheels/<wheel>, downloaded unless already there; returns 'cached' or 'downloaded'."""
    target = WHEEL_CACHE / wheel.filename
    if target.exists():
        if file_sha256(target) == wheel.sha256:
            return "cached"
        target.unlink()
    with tempfile.TemporaryDirectory(dir=WHEEL_CACHE, prefix=".download-") as tmp:
        command = [sys.executable, "-m", "pip", "download", "--quiet", "--disable-pip-version-check",
                   "--only-binary=:all:", "--no-deps", "--python-version", wheel.python,
                   "--platform", wheel.pip_platform, "--dest", tmp, MUJOCO]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            raise BuildError(f"{' '.join(command)} failed:\n{result.stdout}{result.stderr}")
        got = sorted(os.listdir(tmp))
        if got != [wheel.filename]:
            raise BuildError(f"pip download for {wheel.platform} / Python {wheel.python} gave {got}, "
                             f"expected [{wheel.filename}]")
        if (digest := file_sha256(Path(tmp, wheel.filename))) != wheel.sha256:
            raise BuildError(f"{wheel.filename}: SHA-256 {digest}, pinned {wheel.sha256}")
        os.replace(Path(tmp, wheel.filename), target)
    return "downloaded"


def fetch_wheels() -> None:
    WHEEL_CACHE.mkdir(parents=True, exist_ok=True)
    with concurrent.futures.ThreadPoolExecutor(len(WHEELS)) as pool:
        states = list(pool.map(fetch_wheel, WHEELS))
    for wheel, state in zip(WHEELS, states):
        print(f"  {state:10s} {wheel.filename}")


# --- 2. stage ----------------------------------------------------------------------------

def check_kernels() -> None:
    """Every platform's library is built (before any download: without them no zip is right)."""
    missing = [member for member in map(kernel_member, PLATFORMS) if not (ROOT / member).is_file()]
    if missing:
        raise BuildError(f"the compiled kernel is not built ({', '.join(missing)} missing): "
                         "run `make kernel` (tools/build_kernel.py)")


def source_files(blender_ext: types.ModuleType) -> list[str]:
    """The checkout's files that go into the extension, as paths relative to ROOT.

    Files git tracks or would track (not ignored), minus the manifest's own
    [build] paths_exclude_pattern, applied with Blender's matcher.
    """
    build = tomllib.loads((ROOT / MANIFEST).read_text(encoding="utf-8")).get("build", {})
    if "paths" in build:
        raise BuildError("the manifest's [build] `paths` is not supported here: use paths_exclude_pattern")
    excluded = blender_ext.PathPatternMatch(build.get("paths_exclude_pattern", []))
    listing = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                             cwd=ROOT, capture_output=True, check=True).stdout.decode()
    kept = []
    for rel in sorted(set(filter(None, listing.split("\0")))):
        if not (ROOT / rel).is_file():  # deleted in the working tree
            continue
        parts = rel.split("/")
        dirs = ["/".join(parts[:i]) + "/" for i in range(1, len(parts))]
        if any(excluded.test_path(path) for path in (*dirs, rel)):
            continue
        kept.append(rel)
    return kept


def staged_manifest(platform: str) -> str:
    """The repository's manifest with `platforms` (this one) and `wheels` (its two) added as
    top-level keys."""
    wheels = [wheel_path(w) for w in wheels_of(platform)]
    text = (ROOT / MANIFEST).read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    # Top-level keys must precede the first table.
    first_table = next((i for i, line in enumerate(lines) if line.lstrip().startswith("[")), len(lines))
    added = ["\n# Added by tools/build_extension.py.\n",
             f'platforms = ["{platform}"]\n',
             "wheels = [\n", *(f'  "{path}",\n' for path in wheels), "]\n\n"]
    staged = "".join(lines[:first_table] + added + lines[first_table:])
    expected = tomllib.loads(text) | {"platforms": [platform], "wheels": wheels}
    assert tomllib.loads(staged) == expected
    return staged


def staged_files(files: list[str], platform: str) -> list[str]:
    """What a platform's stage holds besides its manifest and wheels: the source files and
    the platform's library."""
    return [*files, kernel_member(platform)]


def stage(files: list[str]) -> None:
    """build/stage/PLATFORM for every platform."""
    if STAGE.exists():
        shutil.rmtree(STAGE)
    for platform in PLATFORMS:
        folder = STAGE / platform
        for rel in staged_files(files, platform):
            (folder / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, folder / rel)
        (folder / MANIFEST).write_text(staged_manifest(platform), encoding="utf-8")
        (folder / "wheels").mkdir()
        for wheel in wheels_of(platform):
            try:
                os.link(WHEEL_CACHE / wheel.filename, folder / "wheels" / wheel.filename)
            except OSError:
                shutil.copy2(WHEEL_CACHE / wheel.filename, folder / "wheels" / wheel.filename)


# --- 4. check ----------------------------------------------------------------------------

def zip_name(platform: str) -> str:
    """What Blender's tool names a platform's zip."""
    manifest = tomllib.loads((ROOT / MANIFEST).read_text(encoding="utf-8"))
    return f"{manifest['id']}-{manifest['version']}-{platform.replace('-', '_')}.zip"


def built_from_this_manifest(zip_manifest: dict[str, object]) -> bool:
    """Whether a zip's manifest is the repository's (besides what the build adds)."""
    source = tomllib.loads((ROOT / MANIFEST).read_text(encoding="utf-8"))
    own = {k: v for k, v in zip_manifest.items() if k not in ("build", "platforms", "wheels")}
    return own == {k: v for k, v in source.items() if k != "build"}


def check_zip(path: Path, platform: str, blender_ext_path: Path,
              expected_files: list[str] | None = None) -> list[str]:
    """What is wrong with one platform's zip (an empty list if nothing).

    Blender's tool validates it; its manifest is the repository's, with [build.generated]
    naming only `platform` and that platform's two mujoco-core wheels (cp311, cp313),
    which are in the zip byte for byte as pinned; no other wheel, no numpy, no
    development files; the platform's compiled kernel where compiled_aero looks for it,
    and no other platform's (which could not load there); the add-on's files present
    (exactly `expected_files` plus the manifest and wheels, when given). On the platform
    this runs on, the bundled wheel for this Python is unpacked and `mujoco` imported
    from it.
    """
    blender_ext = load_blender_ext(blender_ext_path)
    problems = []
    try:
        run_blender_ext(blender_ext_path, "validate", str(path))
    except BuildError as error:
        problems.append(str(error))

    with zipfile.ZipFile(path) as archive:
        names = [info.filename for info in archive.infolist() if not info.is_dir()]
        if (bad := archive.testzip()) is not None:
            problems.append(f"corrupt member {bad}")
        wheels = wheels_of(platform)

        manifest = tomllib.loads(archive.read(MANIFEST).decode("utf-8"))
        generated = manifest.get("build", {}).get("generated", {})
        if generated.get("platforms") != [platform]:
            problems.append(f"[build.generated] platforms {generated.get('platforms')}, expected [{platform!r}]")
        if sorted(generated.get("wheels", [])) != sorted(wheel_path(w) for w in wheels):
            problems.append(f"[build.generated] wheels {generated.get('wheels')}, "
                            f"expected {[wheel_path(w) for w in wheels]}")
        if not built_from_this_manifest(manifest):
            problems.append("manifest differs from the repository's blender_manifest.toml (rebuild)")
        # What Blender reads when it installs the zip.
        installed = dict(manifest)
        blender_ext.pkg_manifest_dict_apply_build_generated_table(installed)
        versions = set()
        for rel in installed.get("wheels", []):
            found = blender_ext.python_versions_from_wheel(os.path.basename(rel))
            if isinstance(found, str):
                problems.append(f"{rel}: {found}")
            else:
                versions |= found
            if not blender_ext.blender_platform_compatible_with_wheel_platform_from_filepath(platform, rel):
                problems.append(f"{rel} is not a {platform} wheel by Blender's rules")
        if versions != {tuple(int(n) for n in p.split(".")) for p in PYTHONS}:
            problems.append(f"bundled wheels cover Python {sorted(versions)}, expected {PYTHONS}")

        zipped_wheels = sorted(n for n in names if n.endswith(".whl"))
        if zipped_wheels != sorted(wheel_path(w)[2:] for w in wheels):
            problems.append(f"wheels in the zip {zipped_wheels}, expected {[w.filename for w in wheels]}")
        for wheel in wheels:
            member = wheel_path(wheel)[2:]
            if member in names and sha256(archive.read(member)) != wheel.sha256:
                problems.append(f"{member} does not match its pinned SHA-256")

        kernels = zipped_kernels(names)
        if kernels != [kernel_member(platform)]:
            problems.append(f"compiled kernels in the zip {kernels}, expected [{kernel_member(platform)!r}]")

        for name in names:
            parts = name.split("/")
            if "numpy" in name.lower():
                problems.append(f"numpy bundled: {name}")
            if parts[0] in FORBIDDEN_TOP or parts[0].startswith("requirements") or "__pycache__" in parts \
                    or name.endswith((".pyc", ".zip")):
                problems.append(f"development file in the zip: {name}")
        for name in REQUIRED:
            if name not in names:
                problems.append(f"missing {name}")
        if expected_files is not None:
            others = {n for n in names if n != MANIFEST and not n.endswith(".whl")}
            expected_set = set(expected_files) - {MANIFEST}
            if missing := sorted(expected_set - others):
                problems.append(f"source files missing from the zip: {missing}")
            if extra := sorted(others - expected_set):
                problems.append(f"files in the zip that are not the staged source: {extra}")

        here = f"{sys.version_info.major}.{sys.version_info.minor}"
        mine = [w for w in wheels if w.python == here]
        if platform == blender_ext.platform_from_this_system() and mine and wheel_path(mine[0])[2:] in names:
            problems += import_check(archive.read(wheel_path(mine[0])[2:]))
    return problems


def import_check(wheel_bytes: bytes) -> list[str]:
    """Import the bundled mujoco, unpacked as Blender does, beside this Python's numpy only.

    The child runs isolated (-I -S): neither the environment's own mujoco nor anything
    else from its site-packages can stand in for a module missing from the wheel.
    """
    import numpy

    with tempfile.TemporaryDirectory() as tmp:
        site = Path(tmp, "site-packages")
        with zipfile.ZipFile(io.BytesIO(wheel_bytes)) as wheel:
            wheel.extractall(site)
        numpy_site = Path(tmp, "numpy-site")
        numpy_site.mkdir()
        numpy_dir = Path(numpy.__file__).parent
        for path in (numpy_dir, numpy_dir.with_name("numpy.libs")):
            if path.exists():
                (numpy_site / path.name).symlink_to(path, target_is_directory=True)
        code = (
            "import sys; sys.path[:0] = sys.argv[1:3]\n"
            "import mujoco, numpy\n"
            "loaded = [m.__file__ for n, m in list(sys.modules.items())\n"
            "          if n.split('.')[0] == 'mujoco' and getattr(m, '__file__', None)]\n"
            "assert loaded and all(f.startswith(sys.argv[1]) for f in loaded), loaded\n"
            "assert numpy.__file__.startswith(sys.argv[2]), numpy.__file__\n"
            "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><body><freejoint/>'\n"
            "                                   '<geom size=\"0.1\"/></body></worldbody></mujoco>')\n"
            "d = mujoco.MjData(m); mujoco.mj_step(m, d)\n"
            "assert d.qpos[2] < 0\n"
            "print(mujoco.__version__)\n"
        )
        result = subprocess.run([sys.executable, "-I", "-S", "-c", code, str(site), str(numpy_site)],
                                capture_output=True, text=True, cwd=tmp)
        if result.returncode != 0:
            return [f"the bundled mujoco does not import:\n{result.stderr}"]
        if result.stdout.strip() != MUJOCO.split("==")[1]:
            return [f"the bundled mujoco is version {result.stdout.strip()}"]
    return []


def check_build(out_dir: Path, blender_ext_path: Path, expected_files: list[str] | None = None) -> None:
    """Every platform's zip is in out_dir and right (`expected_files`: the source files)."""
    names = sorted(p.name for p in out_dir.glob("*.zip"))
    expected = sorted(zip_name(platform) for platform in PLATFORMS)
    problems = [] if names == expected else [f"zips {names}, expected {expected}"]
    for platform in PLATFORMS:
        path = out_dir / zip_name(platform)
        if path.exists():
            staged = None if expected_files is None else staged_files(expected_files, platform)
            problems += [f"{zip_name(platform)}: {p}" for p in
                         check_zip(path, platform, blender_ext_path, staged)]
    if problems:
        raise BuildError("the built zips are wrong:\n  " + "\n  ".join(problems))


# --- main ----------------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--blender-ext", type=Path, help="Blender's blender_ext.py "
                        "(default: the one shipped with the bpy module of this Python)")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    try:
        tool = args.blender_ext or find_blender_ext()
        blender_ext = load_blender_ext(tool)
        check_kernels()
        print(f"wheels ({MUJOCO}, Python {', '.join(PYTHONS)}; {', '.join(PLATFORMS)}) in build/wheels:")
        fetch_wheels()
        files = source_files(blender_ext)
        stage(files)
        print(f"staged {len(files)} source files, a compiled kernel and two wheels per platform "
              f"in build/stage/{{{','.join(PLATFORMS)}}}")

        new = BUILD / "extension.new"
        if new.exists():
            shutil.rmtree(new)
        new.mkdir(parents=True)
        with concurrent.futures.ThreadPoolExecutor(len(PLATFORMS)) as pool:
            logs = list(pool.map(lambda platform: run_blender_ext(
                tool, "build", "--source-dir", str(STAGE / platform), "--output-dir", str(new),
                "--split-platforms"), PLATFORMS))
        print("\n".join(line for log in logs for line in log.splitlines() if line.startswith("building:")))
        check_build(new, tool, files)

        OUT.mkdir(parents=True, exist_ok=True)
        for old in OUT.glob("*.zip"):
            if not (new / old.name).exists():
                old.unlink()
        for built in sorted(new.glob("*.zip")):
            os.replace(built, OUT / built.name)
        new.rmdir()
    except BuildError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    here = f"{sys.version_info.major}.{sys.version_info.minor}"
    imported = (f"; the {blender_ext.platform_from_this_system()} zip's mujoco for Python {here} "
                f"imports and steps beside this numpy"
                if blender_ext.platform_from_this_system() in PLATFORMS and here in PYTHONS else "")
    print(f"checked: validated by Blender's tool; per platform exactly its two mujoco-core wheels "
          f"(Python {' and '.join(PYTHONS)}, pinned SHA-256) and its own compiled kernel only, "
          f"no numpy, the staged source files and no development files{imported} "
          f"({time.perf_counter() - start:.1f} s)")
    for platform in PLATFORMS:
        path = OUT / zip_name(platform)
        print(f"{path.relative_to(ROOT)}  {path.stat().st_size / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
