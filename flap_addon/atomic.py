"""Files replaced whole or not at all, so an interrupted write never leaves half a file."""

import os
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO


def write_atomically(path: Path | str, write: Callable[[BinaryIO], object]) -> Path:
    """Call `write(stream)` on a file beside `path`, flush it to disk, then rename it over `path`."""
    path = Path(path)
    temporary = path.with_name(path.name + ".partial")
    with open(temporary, "wb") as stream:
        write(stream)
        stream.flush()
        os.fsync(stream.fileno())
    temporary.replace(path)
    return path
