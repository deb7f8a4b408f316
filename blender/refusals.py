"""How every Flap operator refuses: the error's own words in Blender's report, nothing done.

A refusal is a `FlapError` naming what is at fault (a rig, a mesh, a setting); the
operator reports it as an error and returns CANCELLED, so a script's `bpy.ops` call
raises it as a RuntimeError with the same words.
"""

import functools

from ..flap_addon.errors import FlapError


def reports_refusals(method):
    """Wrap an operator method taking (self, context, ...): a FlapError it raises is reported
    and the operator is CANCELLED. Blender checks `execute`'s positional arguments, which
    the wrapper keeps at (self, context)."""

    @functools.wraps(method)
    def reporting(self, context, *args):
        try:
            return method(self, context, *args)
        except FlapError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}

    return reporting
