"""An evolution in a child process (the engine's command line), watched without blocking.

Blender's interactive Evolve Flight runs here: the child has its own interpreter, so
its Python never competes with Blender's UI for the GIL, and a crash in it (MuJoCo,
numpy, out of memory) ends the child, not Blender. The child writes its run
directory after every generation (atomically); the parent reads it when it likes.
The child stops by itself when Blender goes (it watches its stdin), and runs at a lower
priority than Blender, so the UI stays smooth while spare CPU still goes to the run.

A child may fly its generations on a Ray cluster instead (`RayCluster`, issue 18). It then
runs in an interpreter of the user's that has Ray, which Blender's Python has not and Flap
does not ship; that interpreter must have this process's MuJoCo and numpy, so the champion
replays and bakes here as it was evolved there.
"""

import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import mujoco
import numpy as np

from ..errors import SettingError
from .history import HistoryRow, read_history
from .run import versions

ENGINE_ROOT = Path(__file__).resolve().parents[2]  # holds flap_addon/
LOG = "worker.log"
# What an interpreter for a Ray run prints: the versions its results depend on, and Ray's.
RAY_PROBE = ("import json, ray\n"
             "from flap_addon.evolution.run import versions\n"
             "print(json.dumps({**versions(), 'ray': ray.__version__}))")
PROBE_TIMEOUT = 120.0  # s: importing Ray and MuJoCo on a loaded machine


@dataclass(frozen=True)
class RayCluster:
    """Where a child run flies its generations: the Ray cluster whose head is at `address`
    (host:port), joined from `python` (an interpreter with Ray), on `workers` actors (0: one
    a CPU of the cluster)."""

    python: str
    address: str
    workers: int = 0

    def check(self) -> None:
        """A SettingError naming the address or the interpreter at fault, before anything
        starts: a child that cannot join the cluster would fail only after its gait search."""
        from .farm import check_reachable

        check_reachable(self.address)
        check_ray_python(self.python)

    def arguments(self) -> list[str]:
        return ["--ray", self.address] + (["--workers", str(self.workers)] if self.workers else [])


_fit_pythons: set[tuple[str, int]] = set()  # interpreters checked (path, mtime): each check imports Ray


def check_ray_python(python: str) -> None:
    """A SettingError unless the interpreter `python` runs Flap's engine with Ray, on the
    MuJoCo and numpy this process has (other versions may fly other numbers)."""
    found = shutil.which(python)  # a path, or a name on PATH
    if found is None:
        raise SettingError(f"The Python with Ray, '{python}', is not there (no such program)")
    path = Path(found).resolve()
    key = (str(path), path.stat().st_mtime_ns)
    if key in _fit_pythons:
        return
    here = versions()
    install = (f"{python} -m pip install mujoco-core=={here['mujoco']} numpy=={here['numpy']} ray (of the "
               "cluster's version)")
    try:
        probe = subprocess.run([python, "-c", RAY_PROBE], capture_output=True, text=True, timeout=PROBE_TIMEOUT,
                               env=child_environment(own_packages=False))
    except (OSError, subprocess.TimeoutExpired) as error:
        raise SettingError(f"The Python with Ray, '{python}', cannot be run ({error})") from error
    if probe.returncode != 0:
        why = (probe.stderr.strip().splitlines() or [f"exit code {probe.returncode}"])[-1]
        raise SettingError(f"The Python with Ray, '{python}', cannot run Flap's engine ({why}); it needs Ray and "
                           f"the MuJoCo and numpy Flap has here: {install}")
    try:
        there = json.loads(probe.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError) as error:
        raise SettingError(f"The Python with Ray, '{python}', did not say its versions (it printed "
                           f"{probe.stdout.strip()[-200:]!r}): is it a Python?") from error
    differ = [f"{name} {there.get(name)} (Flap here: {here[name]})" for name in here if there.get(name) != here[name]]
    if differ:
        raise SettingError(f"The Python with Ray, '{python}', has {', '.join(differ)}: a run flown there may not "
                           f"replay here as it was evolved; install Flap's: {install}")
    _fit_pythons.add(key)


class ChildRun:
    """One `python -m flap_addon evolve` child and the directory it writes."""

    def __init__(self, directory: Path, process: subprocess.Popen[bytes], log: BinaryIO):
        self.directory, self.process, self._log = directory, process, log
        self._seen = 0
        self._history_stamp: tuple[int, int] | None = None
        self.cancelled = False

    @classmethod
    def start(cls, directory: Path | str, generations: int, *, settings_file: Path | str | None = None, seed: int = 0,
              creature_file: Path | str | None = None, resume: bool = False, threads: int = 0,
              cluster: RayCluster | None = None) -> "ChildRun":
        """Start evolving into `directory` (or resume the run in it) up to `generations`, here
        or on `cluster`."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        command = [sys.executable if cluster is None else cluster.python, "-m", "flap_addon", "evolve",
                   "--out", str(directory), "--generations", str(generations), "--threads", str(threads),
                   "--watch-stdin", "--low-priority"] + ([] if cluster is None else cluster.arguments())
        if not resume:
            command += ["--seed", str(seed)]
            if settings_file is not None:
                command += ["--preset", str(settings_file)]
            if creature_file is not None:
                command += ["--creature", str(creature_file)]
        else:
            command.append("--resume")
        log = open(directory / LOG, "ab")
        try:
            process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=log, stderr=subprocess.STDOUT,
                                       cwd=directory, env=child_environment(own_packages=cluster is None),
                                       creationflags=getattr(subprocess, "BELOW_NORMAL_PRIORITY_CLASS", 0))
        except OSError:
            log.close()
            raise
        return cls(directory, process, log)

    @property
    def running(self) -> bool:
        return self.process.poll() is None

    @property
    def returncode(self) -> int | None:
        return self.process.poll()

    def new_generations(self) -> list[HistoryRow]:
        """History rows written since the last call (none if history.csv is unchanged)."""
        path = self.directory / "history.csv"
        try:
            stat = path.stat()
        except FileNotFoundError:
            return []
        stamp = (stat.st_mtime_ns, stat.st_size)
        if stamp == self._history_stamp:
            return []
        self._history_stamp = stamp
        rows = read_history(path)
        fresh, self._seen = rows[self._seen:], len(rows)
        return fresh

    def cancel(self, timeout: float = 0.8) -> None:
        """Stop the child: politely, then for sure. Finished generations stay on disk."""
        self.cancelled = True
        if self.running:
            self.process.terminate()
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.close()

    def close(self) -> None:
        """Release the pipe and the log once the child has ended."""
        if self.process.stdin and not self.process.stdin.closed:
            self.process.stdin.close()
        self._log.close()

    def log_tail(self, lines: int = 6) -> str:
        """The end of what the child printed (its error, after a failure)."""
        try:
            text = (self.directory / LOG).read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""
        return "\n".join(text.strip().splitlines()[-lines:])

    def describe_end(self) -> str:
        """Why the child ended, in words, when it was not asked to."""
        code = self.returncode
        if code == 0:
            return "finished"
        if code is not None and code < 0:
            return f"the evolution process was killed (signal {-code})"
        tail = self.log_tail()
        return f"the evolution process failed (exit code {code})" + (f": {tail}" if tail else "")


def child_environment(own_packages: bool = True) -> dict[str, str]:
    """This interpreter's environment, with the engine importable and, with `own_packages`,
    this interpreter's numpy and mujoco too (for a child of the same Python; another
    interpreter has its own).

    Inside Blender, numpy and mujoco live in Blender's and the extension's own
    site-packages, which a plain interpreter would not search."""
    # A module's __file__ may be None; these two are packages on disk, so theirs is set.
    paths = [str(ENGINE_ROOT)] + [str(Path(module.__file__).resolve().parent.parent)  # type: ignore[arg-type]
                                  for module in ((mujoco, np) if own_packages else ())]
    environment = dict(os.environ)
    environment["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))
    return environment
