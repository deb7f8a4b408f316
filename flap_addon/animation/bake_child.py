"""A bake flown in a child process, watched without blocking: Bake Flight from Blender's UI.

A long flight takes its time to fly again (the longest, 600 s, over a minute), and the
simulation flies a whole flight in one call: in Blender's own process it would hold the UI
until it ends. Here the child (this module run as `python -m`, the engine alone) flies it and
writes the motion to a file; the parent looks when it likes, and cancelling ends the
child, so nothing is left of the bake. The keys are those of an in-process bake, bit for
bit: the same record, flown by the same code on the same machine.
"""

import json
import subprocess
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..evolution.child_run import ENGINE_ROOT, child_environment
from ..flight.simulator import Evaluation
from .bake import BakedMotion, BakeError

# This module as the child imports it: the engine on its own (flap_addon.…), not Blender's name for it
CHILD_MODULE = ".".join(Path(__file__).resolve().relative_to(ENGINE_ROOT).with_suffix("").parts)
JOB, MOTION, REFUSAL, STDERR = "job.json", "motion.npz", "refusal.txt", "stderr.txt"
_EVALUATION = ("fitness", "failed", "exploded", "steps", "closest")


class BakeInChild:
    """One child flying a bake into its own temporary directory."""

    def __init__(self, directory: tempfile.TemporaryDirectory[str], process: subprocess.Popen[bytes]):
        self._directory, self.process = directory, process
        self.path = Path(directory.name)

    @classmethod
    def start(cls, record_text: str, fps: float, armature_world: ArrayLike, bone_rest: Mapping[str, ArrayLike],
              first_frame: int = 0) -> "BakeInChild":
        """Fly the champion of the run stored as `record_text` and sample it (`RunRecord.bake`'s arguments)."""
        directory = tempfile.TemporaryDirectory(prefix="flap_bake_")
        path = Path(directory.name)
        job = {"record": record_text, "fps": fps, "first_frame": first_frame,
               "armature_world": np.asarray(armature_world, float).tolist(),
               "bone_rest": {bone: np.asarray(matrix, float).tolist() for bone, matrix in bone_rest.items()}}
        (path / JOB).write_text(json.dumps(job), encoding="utf-8")
        command = [sys.executable, "-m", CHILD_MODULE, str(path)]
        try:
            with open(path / STDERR, "wb") as stderr:
                process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                           stderr=stderr, cwd=path, env=child_environment())
        except OSError:
            directory.cleanup()
            raise
        return cls(directory, process)

    @property
    def running(self) -> bool:
        return self.process.poll() is None

    def wait(self) -> BakedMotion:
        """Block until the child ends (scripts and tests), then its motion (see `motion`)."""
        self.process.wait()
        return self.motion()

    def motion(self) -> BakedMotion:
        """What the child baked, once it has ended; its refusal as a BakeError. The directory goes."""
        try:
            code = self.process.poll()
            if code is None:
                raise RuntimeError("the bake process is still running")
            refusal = self.path / REFUSAL
            if refusal.exists():
                raise BakeError(refusal.read_text(encoding="utf-8"))
            if code != 0 or not (self.path / MOTION).exists():
                tail = (self.path / STDERR).read_text(encoding="utf-8", errors="replace").strip()
                why = f"was killed (signal {-code})" if code < 0 else f"failed (exit code {code})"
                raise BakeError(f"The bake process {why}; nothing was keyed"
                                + (f": {tail.splitlines()[-1]}" if tail else ""))
            return _read_motion(self.path / MOTION)
        finally:
            self.close()

    def cancel(self) -> None:
        """Stop the child and forget what it did."""
        if self.running:
            self.process.kill()
        self.process.wait()
        self.close()

    def close(self) -> None:
        self._directory.cleanup()


def _write_motion(path: Path, motion: BakedMotion) -> None:
    evaluation = motion.evaluation
    bones = list(motion.bones)
    np.savez(path, fps=motion.fps, times=motion.times, armature=motion.armature, bone_names=np.array(bones, str),
             bone_rotations=np.array([motion.bones[bone] for bone in bones]),
             rest_bones=np.array(motion.rest_bones, str), flown=motion.flown,
             duration_steps=evaluation.duration_steps,
             **{name: getattr(evaluation, name) for name in _EVALUATION})


def _read_motion(path: Path) -> BakedMotion:
    with np.load(path, allow_pickle=False) as saved:
        evaluation = Evaluation(saved["fitness"], saved["failed"], saved["exploded"], saved["steps"],
                                saved["closest"], int(saved["duration_steps"]))
        bones = dict(zip(saved["bone_names"].tolist(), saved["bone_rotations"]))
        return BakedMotion(float(saved["fps"]), saved["times"], saved["armature"], bones,
                           tuple(saved["rest_bones"].tolist()), evaluation, float(saved["flown"]))


def main(directory: str) -> int:
    """The child: the job in `directory` baked into its motion file, or its refusal in words."""
    from ..errors import FlapError
    from ..run_record import RunRecord

    path = Path(directory)
    job = json.loads((path / JOB).read_text(encoding="utf-8"))
    try:
        record = RunRecord.loads(job["record"])
        motion = record.bake(job["fps"], np.array(job["armature_world"]),
                             {bone: np.array(matrix) for bone, matrix in job["bone_rest"].items()},
                             first_frame=job["first_frame"])
    except FlapError as error:
        (path / REFUSAL).write_text(str(error), encoding="utf-8")
        return 1
    _write_motion(path / (MOTION + ".partial.npz"), motion)
    (path / (MOTION + ".partial.npz")).replace(path / MOTION)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
