"""An evolution in a child process (the engine's command line), watched without blocking.

Blender's interactive Evolve Flight runs here: the child has its own interpreter, so
its Python never competes with Blender's UI for the GIL, and a crash in it (MuJoCo,
numpy, out of memory) ends the child, not Blender. The child writes its run
directory after every generation (atomically); the parent reads it when it likes.
The child stops by itself when Blender goes (it watches its stdin), and runs at a lower
priority than Blender, so the UI stays smooth while spare CPU still goes to the run.
"""

import os
import subprocess
import sys
from pathlib import Path
from typing import BinaryIO

import mujoco
import numpy as np

from .history import HistoryRow, read_history

ENGINE_ROOT = Path(__file__).resolve().parents[2]  # holds flap_addon/
LOG = "worker.log"


class ChildRun:
    """One `python -m flap_addon evolve` child and the directory it writes."""

    def __init__(self, directory: Path, process: subprocess.Popen[bytes], log: BinaryIO):
        self.directory, self.process, self._log = directory, process, log
        self._seen = 0
        self._history_stamp: tuple[int, int] | None = None
        self.cancelled = False

    @classmethod
    def start(cls, directory: Path | str, generations: int, *, settings_file: Path | str | None = None, seed: int = 0,
              creature_file: Path | str | None = None, resume: bool = False, threads: int = 0) -> "ChildRun":
        """Start evolving into `directory` (or resume the run in it) up to `generations`."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        command = [sys.executable, "-m", "flap_addon", "evolve", "--out", str(directory),
                   "--generations", str(generations), "--threads", str(threads), "--watch-stdin",
                   "--low-priority"]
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
                                       cwd=directory, env=child_environment(),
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


def child_environment() -> dict[str, str]:
    """This interpreter's environment, with the engine and its packages importable.

    Inside Blender, numpy and mujoco live in Blender's and the extension's own
    site-packages, which a plain interpreter would not search."""
    # A module's __file__ may be None; these two are packages on disk, so theirs is set.
    paths = [str(ENGINE_ROOT)] + [str(Path(module.__file__).resolve().parent.parent)  # type: ignore[arg-type]
                                  for module in (mujoco, np)]
    environment = dict(os.environ)
    environment["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))
    return environment
