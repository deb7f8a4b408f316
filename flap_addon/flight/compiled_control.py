"""The control step in C (kernel/control_kernel.c): FlightSimulator's loop without numpy's calls.

Between two calls of MuJoCo the numpy loop makes about a hundred small array operations per
control step (senses, network, wing oscillator, reward), which cost as much as a fifth of a
generation. The same arithmetic in C, in numpy's order, runs one of two ways:

- between MuJoCo's calls, two calls a control step: `control` before the physics, `score`
  after it (flights whose drag numpy computes between the substeps);
- inside MuJoCo's step (under the compiled drag, which needs no Python between substeps): as
  MuJoCo's control callback, at each control step's start, so that one call of the batch flies
  INSIDE_CHUNK control steps on its threads, and `settle` scores the last after the call.
  A call costs MuJoCo's thread pool a synchronisation, which a control step's few
  milliseconds of physics could not hide (docs/performance.md).

Both write into the very arrays the numpy loop keeps (the wing controller's phase and latched
beat, the evaluation's fitness, steps, ...), so the loops are one flight, and a flight is the
same to the bit every way (tests/engine/test_compiled_control.py): nothing is recorded of
which one flew it.

It lives in the library of the compiled drag (compiled_aero.load); where that cannot load the
numpy loop flies. Traces and poses are numpy's only (FlightSimulator.evaluate).
"""

import ctypes
import math
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import compiled_aero, controller

FORMAT = 1  # control_kernel.c's FLAP_CONTROL_FORMAT
# A model whose control step runs inside MuJoCo's carries [MODEL_MAGIC, its id] as this
# numeric field (control_kernel.c's FLAP_CONTROL_NAME, FLAP_CONTROL_MAGIC), and its row + 1 in
# each simulation's userdata[0].
MODEL_FIELD, MODEL_MAGIC = "flap_control", 1179402563.0
INSIDE_CHUNK = 15  # control steps a call (0.25 s): a creature that falls flies on at most that long unseen
_ATTACHING = threading.Lock()  # flap_attach's table is one for the process (ctypes calls drop the GIL)
CONTROLLER_CODES = {"paper": 0, "modulated": 1, "mirrored": 2}
MAX_INPUTS, MAX_HIDDEN, MAX_OUTPUTS, MAX_PARTS = 16, 256, 16, 256  # control_kernel.c's
_ATAN2 = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_double, ctypes.c_double)
_DOUBLE, _INT64, _BYTE = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int64), ctypes.POINTER(ctypes.c_uint8)


# control_kernel.c's flap_flight, field for field
_FIELDS: list[tuple[str, Any]] = [(name, ctypes.c_int) for name in (
    "format", "inputs", "hidden", "outputs", "genes", "controller", "steering_offsets", "roll_input",
    "rate_inputs", "natural", "early_stop", "tilt_check", "reflexes", "head", "torso", "bodies",
    "actuators", "sensors", "warning_kinds", "substeps", "callbacks_per_substep", "control_steps", "count")] + [
    ("servo_columns", ctypes.c_int * 4), ("angle_columns", ctypes.c_int * 2)] + [
    (name, ctypes.c_double) for name in (
        "flap_amplitude", "feather_amplitude", "control_step", "frequency_low", "frequency_high",
        "steering", "flap_share", "feather_share", "roll_reflex", "pitch_reflex", "reflex_lead")] + [
    ("target", ctypes.c_double * 3)] + [
    (name, ctypes.c_double) for name in (
        "floor", "upright", "start_distance", "reach", "speed_squared", "power_budget", "steady_rate")] + [
    ("atan2", _ATAN2), ("genomes", _DOUBLE)] + [(name, _DOUBLE) for name in (
        "qpos", "ctrl", "xipos", "xmat", "sensordata", "force", "velocity")] + [
    ("warning", ctypes.POINTER(ctypes.c_int32))] + [
    (name, ctypes.c_int64) for name in (
        "qpos_row", "ctrl_row", "xipos_row", "xmat_row", "sensor_row", "force_row", "velocity_row",
        "warning_row")] + [
    (name, _DOUBLE) for name in (
        "phase", "beats", "latched", "frequency", "offsets", "previous_flaps", "before", "fitness",
        "closest")] + [
    ("steps", _INT64), ("warnings", _INT64), ("calls", _INT64), ("scored", _INT64), ("datas", ctypes.c_void_p)] + [
    (name, _BYTE) for name in ("failed", "exploded", "bad", "flying")]


class Flight(ctypes.Structure):
    """control_kernel.c's flap_flight."""

    _fields_ = _FIELDS


def _c_library_atan2() -> Any:
    """The C library's atan2, the one CPython's math.atan2 calls (after its special cases,
    which control_kernel.c makes too), so that both loops take the same bits."""
    library = ctypes.CDLL("ucrtbase" if sys.platform == "win32" else None)  # None: the process's own symbols
    function = _ATAN2(("atan2", library))
    if function(1.0, 3.0) != math.atan2(1.0, 3.0):
        raise compiled_aero.KernelUnavailable("the C library's atan2 is not the one Python's math module calls")
    return function


class Functions:
    """The library's two control-step functions, typed."""

    def __init__(self, library: ctypes.CDLL):
        if library.flap_control_format() != FORMAT:
            raise compiled_aero.KernelUnavailable("the compiled kernel lays out the control step otherwise")
        self.control = library.flap_control
        self.control.argtypes = (ctypes.POINTER(Flight), ctypes.c_int, _INT64)
        self.control.restype = ctypes.c_int
        self.score = library.flap_score
        self.score.argtypes = (ctypes.POINTER(Flight), ctypes.c_int, _INT64)
        self.score.restype = ctypes.c_int
        self.atan2 = _c_library_atan2()
        self.settle = library.flap_settle
        self.settle.argtypes = (ctypes.POINTER(Flight), ctypes.c_int, _INT64, ctypes.c_int64)
        self.settle.restype = ctypes.c_int
        self.attach = library.flap_attach
        self.attach.argtypes = (ctypes.c_double, ctypes.POINTER(Flight))
        self.attach.restype = ctypes.c_int
        self.sum = library.flap_sum
        self.sum.argtypes = (_DOUBLE, ctypes.c_int64)
        self.sum.restype = ctypes.c_double


_functions: Functions | None = None


def functions() -> Functions | None:
    """The control step's functions, or None where the compiled kernel cannot run."""
    global _functions
    if _functions is None and compiled_aero.unavailable() is None:
        try:
            _functions = Functions(compiled_aero.load().library)
        except (compiled_aero.KernelUnavailable, OSError, AttributeError):
            return None
    return _functions


def inside_mujoco() -> bool:
    """Whether Flap's control callback is MuJoCo's (someone else's may hold the place)."""
    return functions() is not None and compiled_aero.load().control_installed()


def supports(hidden: int, inputs: int, variant: str, bodies: int, actuators: int, sensors: int) -> bool:
    """Whether control_kernel.c's fixed buffers hold a flight of this size and controller."""
    return (variant in CONTROLLER_CODES and 0 < inputs <= MAX_INPUTS and 0 < hidden <= MAX_HIDDEN
            and controller.output_count(variant) <= MAX_OUTPUTS and 1 < bodies <= MAX_PARTS
            and actuators <= MAX_PARTS and 6 <= sensors and sensors % 6 == 0 and sensors // 6 <= MAX_PARTS)


def _pointer(array: NDArray[Any], kind: Any) -> Any:
    return array.ctypes.data_as(kind)


# numpy's dtype.str -> the pointer the C side takes it as
_KINDS = {"<f8": _DOUBLE, "<i8": _INT64, "|b1": _BYTE, "<i4": ctypes.POINTER(ctypes.c_int32),
          "<u8": ctypes.c_void_p}


def _row(array: NDArray[Any]) -> int:
    """A bound batch array's row stride in its items; each row must be contiguous."""
    if array[0].size > 1 and not array[0].flags.c_contiguous:
        raise ValueError("a batch array's rows must each be contiguous for the control step")
    return array.strides[0] // array.itemsize


class CompiledLoop:
    """One evaluation's control steps in C over the arrays `state` names (kept alive here).

    `settings`: Flight's scalar fields; `batch`: the bound batch arrays (qpos, ctrl, xipos,
    xmat, sensordata, force, velocity) and its warning counters; `state`: the evaluation's
    own (count, ...) arrays.
    """

    def __init__(self, functions: Functions, settings: dict[str, Any], batch: dict[str, NDArray[Any]],
                 state: dict[str, NDArray[Any]]):
        self._functions, self._keep = functions, (batch, state)
        flight = Flight(format=FORMAT, atan2=functions.atan2, **settings)
        for name, array in {**batch, **state}.items():
            setattr(flight, name, _pointer(array, _KINDS[array.dtype.str]))
        for name, array in batch.items():
            setattr(flight, {"sensordata": "sensor"}.get(name, name) + "_row", _row(array))
        for name, array in state.items():
            if not array.flags.c_contiguous:
                raise ValueError(f"the control step's {name} array must be contiguous")
        self._flight = ctypes.pointer(flight)
        self.flying = state["flying"]

    def control(self, rows: NDArray[np.int64]) -> None:
        """The servo targets of creatures `rows` into the batch's ctrl."""
        _accepted(self._functions.control(self._flight, len(rows), _pointer(rows, _INT64)))

    def score(self, rows: NDArray[np.int64]) -> NDArray[np.bool_]:
        """The step just flown judged for creatures `rows`; which of them fly on."""
        _accepted(self._functions.score(self._flight, len(rows), _pointer(rows, _INT64)))
        flying: NDArray[np.bool_] = self.flying[rows]
        return flying

    @contextmanager
    def inside(self, model: float) -> Iterator[None]:
        """The flight attached to the model of id `model`: MuJoCo's control callback flies it."""
        with _ATTACHING:
            status = self._functions.attach(model, self._flight)
        if status == -1:
            raise RuntimeError("too many flights fly inside MuJoCo's step at once")
        _accepted(status)
        try:
            yield
        finally:
            with _ATTACHING:
                self._functions.attach(model, None)

    def settle(self, rows: NDArray[np.int64], steps: int) -> NDArray[np.bool_]:
        """After a call that flew the flight to `steps` control steps: the last one scored for
        creatures `rows`; which of them fly on."""
        _accepted(self._functions.settle(self._flight, len(rows), _pointer(rows, _INT64), steps))
        flying: NDArray[np.bool_] = self.flying[rows]
        return flying


def _accepted(status: int) -> None:
    """A control-step function's status: below 0, it did not read the flight it was given."""
    if status < 0:
        raise RuntimeError("the compiled control step refused its flight")
