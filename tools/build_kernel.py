"""Build the compiled aerodynamic kernel for every shipped platform (`make kernel`).

    python tools/build_kernel.py [--platforms linux-x64,windows-x64,macos-arm64] [--out DIR] [--check]

The C files of flap_addon/flight/kernel (SOURCES: the drag, aero_kernel.c, and the control
step, control_kernel.c) into one library each, cross-compiled by zig cc (the `ziglang`
package, pinned in requirements.txt, so no compiler need be installed) against the MuJoCo
headers that the installed mujoco-core wheel carries; the libraries link against nothing of
MuJoCo's, only the C library. Written to flap_addon/flight/kernel/flap_aero-PLATFORM.EXT
(compiled_aero.library_path), where the engine loads this platform's and `make extension`
packs each platform's into its zip. The build is reproducible: same checkout, same bytes
(no paths, times or build ids end up in the files); `--check` builds twice, in two
temporary folders, and fails if they differ.
"""

import argparse
import hashlib
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import mujoco  # noqa: E402  (the headers of the wheel that runs here)

from flap_addon.flight.compiled_aero import KERNEL_FOLDER, SUFFIXES, library_path  # noqa: E402

SOURCES = (KERNEL_FOLDER / "aero_kernel.c", KERNEL_FOLDER / "control_kernel.c")
HEADERS = Path(mujoco.__file__).parent / "include"
# zig's target triple per platform: glibc 2.17 as manylinux2014 (older than any Blender's),
# macOS 11 as Blender 4.2's minimum.
TARGETS = {"linux-x64": ["-target", "x86_64-linux-gnu.2.17", "-fPIC"],
           "windows-x64": ["-target", "x86_64-windows-gnu"],
           "macos-arm64": ["-target", "aarch64-macos.11.0"]}
# IEEE arithmetic as the numpy reference does it: no contraction into FMAs (which aarch64
# and AVX2 have) and never -ffast-math; stripped (-s: zig's own C runtime objects carry debug
# info naming the build folder), so the bytes are the checkout's alone. SOURCE_DATE_EPOCH 0
# (ENVIRONMENT) stamps the Windows library's header with 0 instead of the time.
FLAGS = ["-std=c11", "-O3", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra", "-Werror",
         "-Wno-psabi", "-g0", "-s", "-shared"]
ZIG_CACHE = ROOT / "build" / "zig-cache"  # zig's C runtimes per target, built once (a minute each)


class KernelBuildError(Exception):
    pass


def build(platform: str, out: Path, work: Path) -> Path:
    """One platform's library into `out`, compiled in `work` (zig's cache is kept there)."""
    target = out / library_path(platform).name
    for source in SOURCES:
        shutil.copyfile(source, work / source.name)
    command = [sys.executable, "-m", "ziglang", "cc", *TARGETS[platform], *FLAGS, "-I", str(HEADERS),
               *(source.name for source in SOURCES), "-o", target.name]
    env = {"ZIG_GLOBAL_CACHE_DIR": str(ZIG_CACHE), "ZIG_LOCAL_CACHE_DIR": str(work / "zig-local"),
           "SOURCE_DATE_EPOCH": "0", "PATH": "/usr/bin:/bin"}
    result = subprocess.run(command, cwd=work, capture_output=True, text=True, env=env)
    if result.returncode != 0:
        raise KernelBuildError(f"zig cc for {platform} failed:\n{result.stdout}{result.stderr}")
    out.mkdir(parents=True, exist_ok=True)
    shutil.move(work / target.name, target)
    return target


def build_all(platforms: list[str], out: Path) -> dict[str, str]:
    """Each platform's library into `out`; their SHA-256s."""
    digests = {}
    for platform in platforms:
        with tempfile.TemporaryDirectory(prefix=f"flap-kernel-{platform}-") as work:
            path = build(platform, out, Path(work))
        digests[platform] = hashlib.sha256(path.read_bytes()).hexdigest()
    return digests


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--platforms", default=",".join(SUFFIXES),
                        help="comma-separated, of: " + ", ".join(SUFFIXES))
    parser.add_argument("--out", type=Path, default=KERNEL_FOLDER)
    parser.add_argument("--check", action="store_true", help="build twice elsewhere and compare the bytes")
    args = parser.parse_args(argv)
    platforms = [name for name in args.platforms.split(",") if name]
    unknown = sorted(set(platforms) - set(SUFFIXES))
    if unknown:
        parser.error(f"unknown platform(s) {', '.join(unknown)}; the platforms are {', '.join(SUFFIXES)}")
    try:
        digests = build_all(platforms, args.out)
        if args.check:
            with tempfile.TemporaryDirectory() as first, tempfile.TemporaryDirectory() as second:
                again = [build_all(platforms, Path(folder)) for folder in (first, second)]
            differing = [name for name in platforms if len({digests[name], again[0][name], again[1][name]}) > 1]
            if differing:
                raise KernelBuildError(f"not reproducible: {', '.join(differing)} differ between builds")
    except KernelBuildError as failure:
        print(f"build_kernel.py: {failure}", file=sys.stderr)
        return 1
    for name, digest in digests.items():
        print(f"  {library_path(name).name}  sha256 {digest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
