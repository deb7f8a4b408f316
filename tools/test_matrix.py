"""`make test-matrix`: the Blender and engine suites under every Blender of tests/matrix.txt.

Each lane (a line of tests/matrix.txt: lane, bpy, Python, numpy) gets a virtual environment
of its own, build/matrix/LANE, made on first use and reused afterwards while its stamp (the
lane's pins) is unchanged: that bpy and numpy, with mujoco-core, pytest and ziglang as
pinned in requirements.txt. The host's pip downloads the wheels for the lane's Python into
build/matrix/wheels/LANE (kept, so a remade venv installs from there); the lane's pip installs
from that folder alone. The Python is the one running this when its version is the lane's
(the Python of `make test`), else Debian's: the host's /usr/bin/pythonX.Y, its `pythonX.Y`
and `pythonX.Y-venv` packages installed with apt-get when missing, and where the host's
Debian has none (bookworm has no 3.13), trixie's in the Debian root of tools/blender_root.sh
(`make test-blender`'s), where that lane then runs.

Then `python -m pytest tests/blender tests/engine -p no:cacheprovider -q` runs in each venv
(its output kept in build/matrix/LANE.log, and shown when lanes run one at a time; --jobs N
tests N side by side), and this Blender's own extension tool validates each zip of
build/extension. A lane whose Python or wheels cannot be had is reported as unavailable,
with the reason; it and any failed lane make the exit status 1, after the summary table of
all lanes.

Standard library only: it runs before any venv exists.
"""

import argparse
import functools
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MATRIX = ROOT / "tests" / "matrix.txt"
REQUIREMENTS = ROOT / "requirements.txt"
BUILD = ROOT / "build" / "matrix"
FROM_REQUIREMENTS = ("mujoco-core", "pytest", "ziglang")
SUITES = ("tests/blender", "tests/engine")
ZIPS = ROOT / "build" / "extension"  # `make extension`'s, one per platform
COUNTED = ("passed", "failed", "errors", "skipped")


@dataclass
class Lane:
    name: str
    bpy: str
    python: str
    numpy: str


@dataclass
class Result:
    lane: Lane
    status: str = "not run"  # passed, failed, unavailable, setup failed
    reason: str = ""
    python: str = ""  # the interpreter's full version
    counts: dict = field(default_factory=dict)
    seconds: float | None = None  # the suites' wall time
    setup: dict = field(default_factory=dict)  # measured when the venv was made
    zips: str = "-"  # how many of the shipped zips this Blender's extension tool validated


def read_matrix(path: Path) -> list[Lane]:
    lanes = []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        if len(words) != 4:
            raise SystemExit(f"{path}:{number}: expected 'lane bpy python numpy', got {line!r}")
        lanes.append(Lane(*words))
    return lanes


def read_pins(path: Path, names) -> list[str]:
    pins = {}
    for line in path.read_text().splitlines():
        name, _, version = line.split("#", 1)[0].strip().partition("==")
        if version:
            pins[name.strip().lower()] = f"{name.strip()}=={version.strip()}"
    missing = [name for name in names if name not in pins]
    if missing:
        raise SystemExit(f"{path}: no pin for {', '.join(missing)}")
    return [pins[name] for name in names]


def requirements(lane: Lane, pins: list[str]) -> list[str]:
    return [f"bpy=={lane.bpy}", f"numpy=={lane.numpy}", *pins]


def run(command, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(command, text=True, capture_output=True, **kwargs)


@dataclass
class Interpreter:
    """A Python that can make venvs, and where it lives: on the host (`prefix` empty) or in
    the Debian root of tools/blender_root.sh (`prefix` runs a command in there, at the same
    paths)."""
    path: str
    version: str  # X.Y.Z
    where: str
    prefix: tuple = ()

    def command(self, *words) -> list[str]:
        return [*self.prefix, *map(str, words)]


# The root runs commands in a clean environment: unbuffered, so the lane's output shows as it comes.
DEBIAN_ROOT = (str(ROOT / "tools" / "blender_root.sh"), "run", "env", "PYTHONUNBUFFERED=1")
VERSION_PROBE = "import sys, venv, ensurepip; print('%d.%d.%d' % sys.version_info[:3])"


def _version_of(command: list[str]) -> str | None:
    """X.Y.Z of a working interpreter that can make venvs, else None."""
    try:
        done = run([*command, "-c", VERSION_PROBE])
    except OSError:
        return None
    return done.stdout.strip().splitlines()[-1] if done.returncode == 0 and done.stdout.strip() else None


def _apt_install(version: str) -> str:
    """Debian's pythonX.Y and pythonX.Y-venv on the host; '' when installed, else why not."""
    packages = [f"python{version}", f"python{version}-venv"]
    if not shutil.which("apt-get") or os.geteuid() != 0:
        return f"the host cannot apt-get install {' '.join(packages)} (needs Debian and root)"
    print(f"No Python {version}: apt-get install -y {' '.join(packages)}", flush=True)
    done = run(["apt-get", "install", "-y", *packages])
    if done.returncode != 0:  # a fresh machine's package lists may be missing or old
        run(["apt-get", "update"])
        done = run(["apt-get", "install", "-y", *packages])
    if done.returncode != 0:
        last = (done.stderr or done.stdout).strip().splitlines()[-1:] or [""]
        return f"the host's Debian has no {' '.join(packages)}: {last[0]}"
    return ""


@functools.cache  # once a run: lanes of one Python share it (and its apt-get attempts)
def find_python(version: str) -> tuple[Interpreter | None, str]:
    """A Python `version` (X.Y) that can make venvs, or None and why not. In order: the Python
    running this (the one `make test` uses), the host's Debian /usr/bin/pythonX.Y (its
    packages installed with apt-get when missing), and Debian trixie's in the root of
    tools/blender_root.sh, which holds python3.13 and python3.13-venv beside its Blender.
    Never a pyenv or other interpreter that a fresh machine would not have."""
    if "%d.%d" % sys.version_info[:2] == version:
        return Interpreter(sys.executable, "%d.%d.%d" % sys.version_info[:3], "host"), ""
    system = f"/usr/bin/python{version}"
    full = _version_of([system]) if os.path.exists(system) else None
    why_not_host = "" if full else _apt_install(version)
    if not why_not_host:
        full = full or _version_of([system])
        if full:
            return Interpreter(system, full, "host"), ""
        why_not_host = f"the host's {system} cannot make a venv"
    done = run([DEBIAN_ROOT[0], "prepare"])
    if done.returncode != 0:
        return None, f"no Python {version}: {why_not_host}; the Debian root: {_tail(done)}"
    full = _version_of([*DEBIAN_ROOT, system])
    if full is None:
        return None, f"no Python {version}: {why_not_host}; the Debian root has no {system} with venv"
    return Interpreter(system, full, "Debian root", DEBIAN_ROOT), ""


def _tree_bytes(path: Path) -> int:
    total = 0
    for folder, _, files in os.walk(path):
        for name in files:
            total += os.lstat(os.path.join(folder, name)).st_size
    return total


def _site_packages(venv: Path) -> Path:
    return next(venv.glob("lib/python*/site-packages"))


def _tail(done: subprocess.CompletedProcess, lines: int = 3) -> str:
    text = (done.stderr.strip() or done.stdout.strip()).splitlines()
    return " | ".join(line.strip() for line in text[-lines:])


def prepare(lane: Lane, pins: list[str], result: Result) -> list[str] | None:
    """The command that runs the lane's venv python, the venv made (and measured) unless its
    stamp is current; None, with result.status and result.reason set, when it cannot be had."""
    interpreter, why_not = find_python(lane.python)
    if interpreter is None:
        result.status, result.reason = "unavailable", why_not
        return None
    result.python = interpreter.version
    venv = BUILD / lane.name
    stamp = venv / ".stamp"
    measures = venv / ".measured.json"
    python = interpreter.command(venv / "bin" / "python")
    packages = requirements(lane, pins)
    wanted = "\n".join([f"{interpreter.where} {interpreter.path} {interpreter.version}", *packages]) + "\n"
    if stamp.is_file() and stamp.read_text() == wanted and os.path.lexists(venv / "bin" / "python"):
        result.setup = json.loads(measures.read_text()) if measures.is_file() else {}
        print(f"lane {lane.name}: reusing {venv.relative_to(ROOT)}", flush=True)
        return python
    print(f"lane {lane.name}: making {venv.relative_to(ROOT)} with Python {interpreter.version} "
          f"({interpreter.path}, {interpreter.where})", flush=True)
    began = time.monotonic()
    shutil.rmtree(venv, ignore_errors=True)
    done = run(interpreter.command(interpreter.path, "-m", "venv", venv))
    if done.returncode != 0:
        result.status, result.reason = "setup failed", f"venv: {_tail(done)}"
        return None
    # The host's pip fetches the wheels for the lane's Python (the host has the network's
    # certificates, a Debian root may not); the lane's pip installs from that folder alone.
    wheels = BUILD / "wheels" / lane.name
    wheels.mkdir(parents=True, exist_ok=True)
    done = run([sys.executable, "-m", "pip", "--disable-pip-version-check", "download", "--no-cache-dir",
                "--only-binary=:all:", "--python-version", lane.python, "--implementation", "cp",
                "--dest", str(wheels), *packages])
    if done.returncode != 0:
        result.status = "unavailable"
        result.reason = (f"pip cannot get {' '.join(packages[:2])} for Python "
                         f"{interpreter.version}: {_tail(done)}")
        return None
    # The files this lane needs, newly saved or already there: what a fresh machine downloads.
    used = re.findall(r"(?:Saved|File was already downloaded) (\S+)", done.stdout)
    download = sum(os.path.getsize(path) for path in set(used) if os.path.isfile(path))
    done = run([*python, "-m", "pip", "--disable-pip-version-check", "install", "--no-index",
                "--find-links", str(wheels), *packages])
    if done.returncode != 0:
        result.status, result.reason = "setup failed", f"pip install: {_tail(done)}"
        return None
    result.setup = {
        "download_bytes": download,
        "site_packages_bytes": _tree_bytes(_site_packages(venv)),
        "setup_seconds": round(time.monotonic() - began, 1),
    }
    measures.write_text(json.dumps(result.setup) + "\n")
    stamp.write_text(wanted)
    return python


def parse_counts(output: str) -> dict:
    """pytest's closing line ('3 failed, 290 passed, 7 skipped in 80.1s') as counts."""
    for line in reversed(output.splitlines()):
        found = re.findall(r"(\d+) (passed|failed|errors?|skipped|xfailed|xpassed|deselected)\b", line)
        if found and re.search(r" in [\d.]+s", line):
            counts = {}
            for number, word in found:
                word = "errors" if word.startswith("error") else word
                counts[word] = counts.get(word, 0) + int(number)
            return counts
    return {}


def run_suites(lane: Lane, python: list[str], result: Result, show: bool = True) -> None:
    """pytest's output goes to the lane's log, and to the console too when `show` (one lane
    at a time: lanes run side by side would interleave)."""
    log_path = BUILD / f"{lane.name}.log"
    command = [*python, "-m", "pytest", *SUITES, "-p", "no:cacheprovider", "-q"]
    shown = [os.path.relpath(word, ROOT) if word.startswith(str(ROOT)) else word for word in command]
    print(f"lane {lane.name}: {' '.join(shown)}", flush=True)
    # A temporary folder of the lane's own: lanes side by side on the host would otherwise share
    # pytest's /tmp/pytest-of-USER, which each cleans (a Debian root has a /tmp of its own).
    temporary = Path(tempfile.gettempdir()) / f"flap-matrix-{lane.name}"
    temporary.mkdir(exist_ok=True)
    began = time.monotonic()
    lines = []
    with open(log_path, "w") as log, subprocess.Popen(
        command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env={**os.environ, "TMPDIR": str(temporary)}
    ) as process:
        for line in process.stdout:
            if show:
                sys.stdout.write(line)
            log.write(line)
            lines.append(line)
        code = process.wait()
    result.seconds = time.monotonic() - began
    result.counts = parse_counts("".join(lines))
    if code == 0:
        result.status = "passed"
    else:
        result.status = "failed"
        if not result.counts:
            result.reason = f"pytest exited {code} with no closing line (log: {log_path.relative_to(ROOT)})"
    print(f"lane {lane.name}: {result.status}, {_minutes(result.seconds)} ({log_path.relative_to(ROOT)})",
          flush=True)


def validate_zips(lane: Lane, python: list[str], result: Result) -> None:
    """Each shipped zip through this Blender's own extension tool (`blender_ext.py validate`,
    as `blender --command extension validate` runs it): a newer Blender may refuse what 5.0's
    built."""
    tools = sorted((BUILD / lane.name).glob("lib/python*/site-packages/bpy/*/scripts/addons_core/bl_pkg/cli/"
                                            "blender_ext.py"))
    zips = sorted(ZIPS.glob("*.zip"))
    if len(tools) != 1 or not zips:
        _fail(result, f"no zips to validate in {ZIPS.relative_to(ROOT)}" if not zips else
              f"expected one blender_ext.py in the lane's bpy, found {len(tools)}")
        return
    refused = []
    for path in zips:
        done = run([*python, tools[0], "validate", path])
        if done.returncode != 0:
            refused.append(f"{path.name}: {_tail(done)}")
    result.zips = f"{len(zips) - len(refused)}/{len(zips)}"
    print(f"lane {lane.name}: {result.zips} zips valid for {tools[0].relative_to(BUILD / lane.name)}", flush=True)
    if refused:
        _fail(result, "; ".join(refused))


def _fail(result: Result, reason: str) -> None:
    result.status = "failed"
    result.reason = f"{result.reason}; {reason}" if result.reason else reason


def _minutes(seconds) -> str:
    if seconds is None:
        return "-"
    return f"{int(seconds // 60)}:{seconds % 60:04.1f}"


def _megabytes(value) -> str:
    return "-" if value is None else f"{value / 1e6:.0f}"


def table(results: list[Result]) -> str:
    header = ["lane", "bpy", "Python", "numpy", *COUNTED, "wall", "setup", "download MB", "site-packages MB",
              "zips valid", "result"]
    rows = [header]
    for result in results:
        lane, setup = result.lane, result.setup
        counts = [str(result.counts.get(name, 0)) if result.counts else "-" for name in COUNTED]
        rows.append([lane.name, lane.bpy, result.python or lane.python, lane.numpy, *counts,
                     _minutes(result.seconds), _minutes(setup.get("setup_seconds")),
                     _megabytes(setup.get("download_bytes")), _megabytes(setup.get("site_packages_bytes")),
                     result.zips, result.status])
    widths = [max(len(row[column]) for row in rows) for column in range(len(header))]
    lines = ["  ".join(cell.ljust(width) for cell, width in zip(row, widths)).rstrip() for row in rows]
    lines.insert(1, "  ".join("-" * width for width in widths))
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--matrix", type=Path, default=MATRIX)
    parser.add_argument("--lanes", default="", help="lanes to run, e.g. '4.2 5.3' (default: all)")
    parser.add_argument("--jobs", type=int, default=1,
                        help="lanes tested side by side (their venvs are made one after another first)")
    args = parser.parse_args(argv)
    lanes = read_matrix(args.matrix)
    chosen = args.lanes.replace(",", " ").split()
    unknown = set(chosen) - {lane.name for lane in lanes}
    if unknown:
        parser.error(f"no lane {', '.join(sorted(unknown))} in {args.matrix}")
    lanes = [lane for lane in lanes if not chosen or lane.name in chosen]
    pins = read_pins(REQUIREMENTS, FROM_REQUIREMENTS)
    BUILD.mkdir(parents=True, exist_ok=True)
    if args.jobs < 1:
        parser.error("--jobs must be 1 or more")
    results, ready = [], []
    for lane in lanes:
        result = Result(lane)
        results.append(result)
        print(f"\n=== lane {lane.name}: bpy {lane.bpy}, Python {lane.python}, numpy {lane.numpy}", flush=True)
        python = prepare(lane, pins, result)
        if python is None:
            print(f"lane {lane.name}: {result.status.upper()}: {result.reason}", flush=True)
        else:
            ready.append((lane, python, result))

    def test(lane, python, result):
        run_suites(lane, python, result, show=args.jobs == 1)
        validate_zips(lane, python, result)

    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        for done in [pool.submit(test, *work) for work in ready]:
            done.result()
    print("\nmake test-matrix:\n" + table(results))
    for result in results:
        if result.reason:
            print(f"lane {result.lane.name}: {result.status}: {result.reason}")
    bad = [result.lane.name for result in results if result.status != "passed"]
    if bad:
        print(f"not passed: {' '.join(bad)}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
