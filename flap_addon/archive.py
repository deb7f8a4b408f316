"""An .npz (a creature spec, a checkpoint) read whole, or refused by name if it is damaged.

A truncated or edited zip fails in many ways deep inside zipfile and numpy (BadZipFile,
EOFError, zlib.error, a CRC mismatch, an unsupported compression method, a header that
is not an array's): read here once, every one of them is the caller's FlapError.
"""

import struct
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

from .errors import FlapError

_DAMAGED = (OSError, EOFError, ValueError, KeyError, TypeError, zipfile.BadZipFile, zlib.error, struct.error,
            NotImplementedError, RuntimeError, MemoryError)


def read_arrays(source: Path | str | BinaryIO, refusal: Callable[[str], FlapError]) -> dict[str, NDArray[Any]]:
    """Every array in the .npz `source` (no pickle), its members' checksums checked first; else
    the error `refusal` makes of what went wrong (which names the file)."""
    try:
        with zipfile.ZipFile(source) as archive:
            damaged = archive.testzip()
        if damaged is not None:
            raise zipfile.BadZipFile(f"member {damaged} is damaged")
        if not isinstance(source, (str, Path)):
            source.seek(0)
        with np.load(source, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except _DAMAGED as failure:
        raise refusal(f"{type(failure).__name__}: {failure}") from failure
