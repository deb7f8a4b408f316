"""The compiled aerodynamic kernel (kernel/aero_kernel.c): drag inside MuJoCo's step.

Under FlightSettings.kernel "compiled" each model carries its drag surfaces as a table
(the custom numeric field TABLE_NAME, `table`), and one C function installed as MuJoCo's
passive callback turns them into forces at every stage of every step, on the batch's
threads and without the GIL: the drag follows RK4's stages instead of being held over a
substep, and Python calls MuJoCo once per control step. The callback is process-global;
it leaves every model without a table alone.

The library is built per platform by tools/build_kernel.py (zig cc against the headers of
the mujoco-core wheel, so it links against nothing) into kernel/. It serves only the MuJoCo
whose headers built it: `load` refuses any other, and any failure to load leaves `numpy`
(drag.NumpyDrag) in charge (`kernel_for`), said once on the console and in the creature's
inspection (`description`).
"""

import ctypes
import platform
import sys
from _ctypes import FUNCFLAG_CDECL, CFuncPtr
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from .drag import DragSurfaces
from .task import FlightSettings

TABLE_NAME = "flap_aero"  # aero_kernel.c's FLAP_TABLE_NAME
MAGIC = 1179402576.0  # FLAP_MAGIC
TABLE_FORMAT = 1  # FLAP_FORMAT
FIELDS = 11  # FIELDS: the J row (6), -½·ρ·Cd·A, the lever (3), its squared length
LANES = 4  # LANES
KERNEL_FOLDER = Path(__file__).with_name("kernel")
# Blender's platform names (the extension manifest's) and each one's library suffix
SUFFIXES = {"linux-x64": ".so", "windows-x64": ".dll", "macos-arm64": ".dylib"}
EXPORTS = ("flap_init", "flap_passive", "flap_wrenches", "flap_header_version", "flap_table_format",
           "flap_control", "flap_score", "flap_control_format", "flap_sum", "flap_settle", "flap_attach",
           "flap_control_callback")  # from flap_control on: compiled_control.py
_DOUBLES = ctypes.POINTER(ctypes.c_double)


class FlapPassive(CFuncPtr):
    """mjcb_passive's C type, as ctypes.CFUNCTYPE(None, c_void_p, c_void_p) makes it but under
    a name of its own, by which any copy of this module (the add-on's, and a checkout's, in one
    Blender) knows Flap's callback from someone else's."""

    _argtypes_ = (ctypes.c_void_p, ctypes.c_void_p)
    _restype_ = None
    _flags_ = FUNCFLAG_CDECL


class FlapControl(CFuncPtr):
    """mjcb_control's C type, named as FlapPassive is: compiled_control.py's callback."""

    _argtypes_ = (ctypes.c_void_p, ctypes.c_void_p)
    _restype_ = None
    _flags_ = FUNCFLAG_CDECL


def _is_flaps(callback: object) -> bool:
    return type(callback).__name__ in (FlapPassive.__name__, FlapControl.__name__)


class KernelUnavailable(RuntimeError):
    """The compiled kernel cannot run here; the message says why."""


def this_platform() -> str:
    """Blender's name for this machine's platform, '' when Flap ships no library for it."""
    machine = platform.machine().lower()
    if sys.platform.startswith("linux") and machine in ("x86_64", "amd64"):
        return "linux-x64"
    if sys.platform == "win32" and machine in ("amd64", "x86_64"):
        return "windows-x64"
    if sys.platform == "darwin" and machine == "arm64":
        return "macos-arm64"
    return ""


def library_path(platform_name: str) -> Path:
    return KERNEL_FOLDER / f"flap_aero-{platform_name}{SUFFIXES[platform_name]}"


class Kernel:
    """The loaded library: its passive callback and its wrench arithmetic."""

    def __init__(self, path: Path):
        try:
            self.library = ctypes.CDLL(str(path))
            for name in EXPORTS:
                getattr(self.library, name)
        except (OSError, AttributeError) as failure:
            raise KernelUnavailable(f"the compiled kernel {path.name} does not load ({failure})") from failure
        built_for, running = self.library.flap_header_version(), mujoco.mj_version()
        if built_for != running:
            raise KernelUnavailable(f"the compiled kernel {path.name} was built for MuJoCo {built_for}, "
                                    f"this is MuJoCo {running}")
        if self.library.flap_table_format() != TABLE_FORMAT:
            raise KernelUnavailable(f"the compiled kernel {path.name} reads another table format")
        self.path = path
        self.vector_width = self.library.flap_init()  # doubles per vector instruction: 2 or 4 (AVX2)
        self.passive = FlapPassive(("flap_passive", self.library))
        self.control = FlapControl(("flap_control_callback", self.library))
        self._wrenches = self.library.flap_wrenches
        self._wrenches.argtypes = (_DOUBLES, ctypes.c_int, ctypes.c_int, _DOUBLES, _DOUBLES)
        self._wrenches.restype = ctypes.c_int

    def install(self) -> None:
        """Make flap_passive MuJoCo's passive callback, unless someone else's holds the place
        (another copy of Flap's, as an earlier load of the add-on left it, gives it up); and
        flap_control_callback its control callback where that place is free or Flap's
        (else the control step runs between MuJoCo's calls: control_installed)."""
        current = mujoco.get_mjcb_passive()
        if current is not self.passive:
            if current is not None and not _is_flaps(current):
                raise KernelUnavailable("another passive callback is installed in MuJoCo (an add-on of "
                                        "someone else's?), and MuJoCo has room for one")
            mujoco.set_mjcb_passive(self.passive)
        current = mujoco.get_mjcb_control()
        if current is not self.control and (current is None or _is_flaps(current)):
            mujoco.set_mjcb_control(self.control)

    def control_installed(self) -> bool:
        """Whether flap_control_callback is MuJoCo's control callback now."""
        return mujoco.get_mjcb_control() is self.control

    def wrenches(self, table_values: NDArray[np.float64], twists: NDArray[np.float64]) -> NDArray[np.float64]:
        """(n, bodies, 6) body-frame wrenches from twists, as flap_passive computes them."""
        twists = np.ascontiguousarray(twists, dtype=np.float64)
        table_values = np.ascontiguousarray(table_values, dtype=np.float64)
        out = np.empty_like(twists)
        status = self._wrenches(table_values.ctypes.data_as(_DOUBLES), len(table_values), len(twists),
                                twists.ctypes.data_as(_DOUBLES), out.ctypes.data_as(_DOUBLES))
        if status != 0:
            raise ValueError("the compiled kernel cannot read this drag table")
        return out


def uninstall() -> None:
    """Take Flap's callbacks out of MuJoCo (the add-on's unregister), leaving anyone else's be."""
    if _is_flaps(mujoco.get_mjcb_passive()):
        mujoco.set_mjcb_passive(None)
    if _is_flaps(mujoco.get_mjcb_control()):
        mujoco.set_mjcb_control(None)


_loaded: Kernel | None = None
_refusal: str | None = None


def load() -> Kernel:
    """The kernel for this platform, loaded once and installed; KernelUnavailable if it cannot be."""
    global _loaded, _refusal
    if _loaded is not None:
        _loaded.install()  # again: someone may have replaced it since
        return _loaded
    if _refusal is not None:
        raise KernelUnavailable(_refusal)
    try:
        name = this_platform()
        if not name:
            raise KernelUnavailable(f"Flap ships no compiled kernel for {sys.platform} on {platform.machine()}")
        path = library_path(name)
        if not path.is_file():
            raise KernelUnavailable(f"the compiled kernel {path.name} is not installed (make kernel builds it)")
        kernel = Kernel(path)
        kernel.install()
    except KernelUnavailable as refusal:
        _refusal = str(refusal)
        raise
    _loaded = kernel
    return kernel


def unavailable() -> str | None:
    """Why the compiled kernel cannot run here (None: it can)."""
    try:
        load()
    except KernelUnavailable as refusal:
        return str(refusal)
    return None


def kernel_for(flight: FlightSettings) -> str:
    """The kernel a flight under these settings gets here: its own, but "numpy" for "compiled"
    where the library cannot run (said on the console, once a process)."""
    if flight.kernel != "compiled":
        return flight.kernel
    reason = unavailable()
    if reason is None:
        return "compiled"
    if not _said:
        print(f"Flap: {reason}; numpy computes the drag (per substep) and the control step instead, slower",
              file=sys.stderr)
        _said.append(reason)
    return "numpy"


_said: list[str] = []


def description() -> str:
    """One line for the creature's inspection: which kernel flights under "compiled" get, and
    where their control step runs."""
    reason = unavailable()
    if reason is not None:
        return f"Drag kernel: numpy only ({reason}), and numpy's control step"
    assert _loaded is not None
    where = "inside MuJoCo's step" if _loaded.control_installed() else \
        "between MuJoCo's calls (another control callback holds MuJoCo's place)"
    return (f"Drag kernel: compiled ({_loaded.path.name}, {_loaded.vector_width} doubles a vector), "
            f"at every RK4 stage; the control step in C, {where}")


def table(surfaces: DragSurfaces, body_ids: NDArray[np.intp]) -> NDArray[np.float64]:
    """The drag table a model carries for flap_passive: a header; each body's id and run of
    slots, its triangles in NumpyDrag's order padded with zeros to a multiple of LANES; then,
    field by field over all slots, each triangle's J row, -½·ρ·Cd·A, lever and the lever's
    squared length."""
    order = np.argsort(surfaces.body_index, kind="stable")
    counts = np.bincount(surfaces.body_index, minlength=surfaces.body_count)
    slots = -(-counts // LANES) * LANES
    first = np.concatenate([[0], np.cumsum(slots)[:-1]])
    lever = surfaces.lever[order]
    values = np.column_stack([surfaces.jacobian[order], -surfaces.coefficient[order], lever,
                              (lever * lever).sum(axis=1)])
    at = np.concatenate([first[body] + np.arange(count) for body, count in enumerate(counts)])
    fields = np.zeros((FIELDS, int(slots.sum())))
    fields[:, at] = values.T
    bodies = np.column_stack([np.asarray(body_ids, float), first, slots])
    header = [MAGIC, TABLE_FORMAT, 1.0 if surfaces.aero == "lift" else 0.0, surfaces.body_count, fields.shape[1]]
    return np.concatenate([header, bodies.ravel(), fields.ravel()])
