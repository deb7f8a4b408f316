"""Work counted, not timed: the Python lines a call runs, which no load on the machine changes.

A guard against a Python loop per triangle (or vertex, or edge) compares the lines run for
two sizes of one mesh in the same test: vectorised numpy runs about the same lines for both,
a loop runs as many more as there are more elements. Times belong in `make bench`.
"""

import os
import sys


class LineCount:
    """`with LineCount() as count: …` counts the Python lines run in this thread inside the
    block (`count.lines`); given `under`, a folder, only the lines of its files."""

    def __init__(self, under=None):
        self.under = None if under is None else os.path.join(str(under), "")
        self.lines = 0

    def __enter__(self):
        self._previous = sys.gettrace()
        sys.settrace(self._called)
        return self

    def __exit__(self, *exception):
        sys.settrace(self._previous)

    def _called(self, frame, event, arg):
        if self.under is not None and not frame.f_code.co_filename.startswith(self.under):
            return None  # this frame's lines are not counted; the calls it makes still are
        return self._line

    def _line(self, frame, event, arg):
        if event == "line":
            self.lines += 1
        return self._line
