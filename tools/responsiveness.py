"""Worker thread or child process for Evolve Flight? Measured, not guessed.

    .venv/bin/python tools/responsiveness.py [--seconds 20]

Blender's UI runs Python on its main thread; a timer there (what keeps the panel and
the viewport alive) must keep firing while the creature evolves. This plays that
main thread: a 10 ms timer loop that records how late each tick comes, while the
default preset evolves (a) in a worker thread of this process, (b) in a child process
(`flap_addon.evolution.child_run`, what Flap uses). Then crash isolation: a fatal error in
(a) takes the whole process (Blender) with it; in (b) only the child.
"""

import argparse
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from flap_addon import presets  # noqa: E402
from flap_addon.evolution.child_run import ChildRun  # noqa: E402
from flap_addon.evolution.run import EvolutionRun, builtin_creature  # noqa: E402

TICK = 0.010  # s: the main thread's timer
CALLBACKS = 15  # Python entries of one redraw (panel draws, header, overlay): each takes the GIL anew


def ticks(seconds: float, busy) -> tuple[list[float], list[float]]:
    """Lateness of each tick, and how long its "redraw" took (s), while `busy()` is true."""
    lateness, redraws, began = [], [], time.perf_counter()
    due = began + TICK
    while time.perf_counter() - began < seconds and busy():
        time.sleep(max(due - time.perf_counter(), 0))
        now = time.perf_counter()
        lateness.append(now - due)
        for _ in range(CALLBACKS):  # Blender releases the GIL between callbacks: sleep(0) does too
            time.sleep(0)
            sum(range(200))
        redraws.append(time.perf_counter() - now)
        due = time.perf_counter() + TICK
    return lateness, redraws


def in_thread(seconds: float, directory: Path) -> tuple[list[float], list[float]]:
    settings = presets.settings("default")
    run = EvolutionRun.start(directory, builtin_creature(settings), settings, seed=1, threads=1)
    stop = threading.Event()

    def evolve():
        while not stop.is_set():
            run.step()

    worker = threading.Thread(target=evolve, daemon=True)
    worker.start()
    try:
        return ticks(seconds, worker.is_alive)
    finally:
        stop.set()
        worker.join()


def in_child(seconds: float, directory: Path) -> tuple[list[float], list[float]]:
    settings_file = presets.PRESETS_DIR / "default.json"
    child = ChildRun.start(directory, 10_000, settings_file=settings_file, seed=1, threads=1)
    try:
        time.sleep(1.0)  # past the child's start-up (imports, model compile)
        return ticks(seconds, lambda: child.running)
    finally:
        child.cancel()


def crash(kind: str) -> tuple[int, str]:
    """Exit code of a process whose evolution worker dies of a fatal error (os.abort)."""
    script = {"thread": "import os, threading, time; threading.Thread(target=os.abort).start(); "
                        "time.sleep(2); print('parent survived')",
              "child": "import subprocess, sys; code = subprocess.run([sys.executable, '-c', "
                       "'import os; os.abort()']).returncode; print('parent survived, child', code)"}[kind]
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    return result.returncode, result.stdout.strip()


def p99(values: list[float]) -> float:
    return sorted(values)[int(0.99 * (len(values) - 1))]


def describe(name: str, measured: tuple[list[float], list[float]], idle: tuple[list[float], list[float]]) -> str:
    """Each measure in ms, and its p99 against idle's, measured in the same session: a ratio, as
    machines and their load differ."""
    parts = []
    for what, values, baseline in zip(("tick late", "redraw"), measured, idle):
        ms = sorted(x * 1000 for x in values)
        parts.append(f"{what}: median {statistics.median(ms):6.2f} p99 {p99(ms):7.2f} worst {ms[-1]:7.2f} ms "
                     f"(p99 ÷ idle {p99(values) / p99(baseline):5.1f})")
    return f"{name:14s} ticks {len(measured[0]):5d}  " + "  ".join(parts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        idle = ticks(min(args.seconds, 5.0), lambda: True)
        thread = in_thread(args.seconds, Path(scratch) / "thread")
        child = in_child(args.seconds, Path(scratch) / "child")
    for name, measured in (("idle", idle), ("worker thread", thread), ("child process", child)):
        print(describe(name, measured, idle))
    for kind in ("thread", "child"):
        code, out = crash(kind)
        print(f"fatal error in a worker {kind}: host process exit code {code}, output {out!r}")


if __name__ == "__main__":
    main()
