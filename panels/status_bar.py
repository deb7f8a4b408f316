"""The running evolution in Blender's status bar, seen from any workspace."""

import bpy

from ..blender import live_run


def draw_status(self, context):
    """Appended to the status bar: the live run's progress (nothing when none runs).

    Takes exactly (self, context): Blender passes every declared argument."""
    live = live_run.current()
    if live is None:
        return
    text = f"Flap: {live.armature_name} {live.generation}/{live.generations}"
    if live.history:
        text += f" · best {live.history[-1]['best']:.0f}"
    elif live.preparing:
        text += f" · {live.preparing}"
    if live.eta is not None:
        text += f" · {format_duration(live.eta)} left"
    row = self.layout.row(align=True)
    row.ui_units_x = 20  # the status bar gives appended items little room otherwise
    if hasattr(row, "progress"):  # Blender 4.0+
        row.progress(factor=live.generation / max(live.generations, 1), type="BAR", text=text)
    else:
        row.label(text=text)
    row.operator("flap.cancel", text="", icon="CANCEL")


def format_duration(seconds: float) -> str:
    """"45 s", "12 min", "3 h 05 min": what an animator reads at a glance."""
    seconds = max(int(round(seconds)), 0)
    if seconds < 60:
        return f"{seconds} s"
    minutes = seconds // 60
    if minutes < 60:
        return f"{minutes} min"
    return f"{minutes // 60} h {minutes % 60:02d} min"


def register():
    bpy.types.STATUSBAR_HT_header.append(draw_status)


def unregister():
    bpy.types.STATUSBAR_HT_header.remove(draw_status)
