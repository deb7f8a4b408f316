"""The evolution going on in this Blender (at most one): followed, stored, cancelled.

Interactive runs are a child process (`flap_addon.run_record.evolve_in_child`): its
interpreter never competes with Blender's UI for the GIL, and a crash in it is reported
here, not suffered. A `bpy.app.timers` callback (`tick`) reads the run directory the
child writes, and after every generation copies the whole run into the armature's Text
(`run_storage.store_run`), so the .blend holds it even if Blender dies next. Esc cancels
it (a keymap item for flap.cancel).

Nothing here holds a Blender ID between ticks (undo and file loads replace them):
the Text and the armature are looked up by name each time. Opening another file
stops the run, so nothing is ever written into the wrong file. No modal operator
runs meanwhile, so autosave and saving go on as usual.
"""

import shutil
import time

import bpy

from ..flap_addon.run_record import RunRecord
from .run_storage import store_run

POLL_INTERVAL = 0.2  # s between looks at the run directory


class LiveRun:
    """An evolution in a child process, seen from Blender."""

    def __init__(self, child, armature_name: str, text_name: str | None, generations: int, done: int):
        self.child, self.armature_name, self.text_name = child, armature_name, text_name
        self.generations, self.resumed_at = generations, done
        self.history = []  # every generation of the run, those before a resume included
        self.started = time.monotonic()
        self.ended = None  # how the run ended, in words, once it has

    @property
    def generation(self) -> int:
        return len(self.history)

    @property
    def elapsed(self) -> float:
        return time.monotonic() - self.started

    @property
    def eta(self) -> float | None:
        flown = self.generation - self.resumed_at
        if flown <= 0:
            return None
        per_generation = self.elapsed / flown
        return per_generation * max(self.generations - self.generation, 0)


_live: LiveRun | None = None


def current() -> LiveRun | None:
    """The live run, or None."""
    return _live


def begin(child, armature, text_name: str | None, generations: int, done: int) -> LiveRun:
    """Follow `child`, storing into the Text `text_name` (None: a new Text at the first generation)."""
    global _live
    _live = LiveRun(child, armature.name, text_name, generations, done)
    if not bpy.app.timers.is_registered(tick):
        bpy.app.timers.register(tick, first_interval=POLL_INTERVAL)
    _redraw()
    return _live


def tick() -> float | None:
    """One look at the child: store new generations, notice its end. The timer's body,
    also called directly by tests (timers never fire in background mode)."""
    live = _live
    if live is None:
        return None
    running = live.child.running  # read first: whatever it wrote before it ended is read below
    fresh = live.child.new_generations()
    live.history.extend(fresh)
    if fresh:
        print(f"Flap: {live.armature_name}: generation {live.generation}/{live.generations}, "
              f"best {fresh[-1]['best']:.1f}", flush=True)
    if running:
        if fresh:
            _store(live)
        _redraw(plot=bool(fresh))
        return POLL_INTERVAL
    ended = "finished" if live.child.returncode == 0 else live.child.describe_end()
    _end(live, ended)
    return None


def cancel() -> LiveRun | None:
    """Stop the live run now; what finished is stored and kept."""
    live = _live
    if live is None:
        return None
    live.child.cancel()
    live.history.extend(live.child.new_generations())
    _end(live, "cancelled")
    return live


def abandon(reason: str) -> None:
    """Stop the live run without touching Blender data (the file it belongs to is closing)."""
    global _live
    live = _live
    if live is None:
        return
    live.child.cancel()
    print(f"Flap: the evolution of '{live.armature_name}' stopped: {reason}; its stored generations "
          "stay in the file it was started in, if that was saved", flush=True)
    _live = None
    shutil.rmtree(live.child.directory, ignore_errors=True)


def _end(live: LiveRun, how: str) -> None:
    """The run's last state into its Text, with how it ended (the panel says so, also after
    the file is saved and opened again)."""
    global _live
    live.child.close()
    _live = None
    live.ended = how
    if live.history:
        _store(live)
    if (live.text_name and bpy.data.texts.get(live.text_name) is not None) or not live.history:
        shutil.rmtree(live.child.directory, ignore_errors=True)  # all of it is in the Text now
    else:
        how += f"; its files are in {live.child.directory}"
    message = f"Flap: the evolution of '{live.armature_name}' {how} at generation {live.generation}"
    print(message, flush=True)
    # An undo step holding the stored run: undoing a later edit comes back here, not to
    # the file as it was before the run.
    bpy.ops.ed.undo_push(message=message[:60])
    _redraw()


def _store(live: LiveRun) -> None:
    """The run directory, whole, into the run's Text (made anew if an undo removed it)."""
    try:
        record = RunRecord.pack(live.child.directory, live.generations, live.ended)
    except FileNotFoundError:  # the child has not written its first generation yet
        return
    text = store_run(bpy.data.objects.get(live.armature_name), record, live.text_name)
    if text is not None:
        live.text_name = text.name


def restore_after_undo() -> None:
    """An undo put back an older Text: write the live run's newest state again."""
    if _live is not None and _live.history:
        _store(_live)


_last_redraw = [0.0]
TEXT_REDRAW_INTERVAL = 1.0  # s: elapsed and time left tick on in the sidebar and status bar


def _redraw(plot: bool = True) -> None:
    """Redraw what shows the run: the sidebars and the status bar about once a second, the
    viewports (the fitness plot) only when a generation came in. Under software OpenGL a
    viewport redraw can take a quarter of a second of the UI's time."""
    now = time.monotonic()
    if not plot and now - _last_redraw[0] < TEXT_REDRAW_INTERVAL:
        return
    _last_redraw[0] = now
    for window in getattr(bpy.context.window_manager, "windows", ()):
        for area in window.screen.areas:
            if area.type == "STATUSBAR":
                area.tag_redraw()
            elif area.type == "VIEW_3D":
                for region in area.regions:
                    if region.type == "UI" or (plot and region.type == "WINDOW"):
                        region.tag_redraw()


@bpy.app.handlers.persistent
def _on_load_pre(*_args) -> None:
    abandon("another file was opened")


@bpy.app.handlers.persistent
def _on_undo(*_args) -> None:
    restore_after_undo()


_HANDLERS = ((bpy.app.handlers.load_pre, _on_load_pre), (bpy.app.handlers.undo_post, _on_undo),
             (bpy.app.handlers.redo_post, _on_undo))
_keymaps = []


def register() -> None:
    for handlers, handler in _HANDLERS:
        handlers.append(handler)
    keyconfig = bpy.context.window_manager.keyconfigs.addon
    if keyconfig is not None:  # Esc cancels the run anywhere; flap.cancel's poll lets it pass otherwise
        keymap = keyconfig.keymaps.new(name="Window", space_type="EMPTY")
        _keymaps.append((keymap, keymap.keymap_items.new("flap.cancel", "ESC", "PRESS")))


def unregister() -> None:
    abandon("Flap was disabled")
    if bpy.app.timers.is_registered(tick):
        bpy.app.timers.unregister(tick)
    for keymap, item in _keymaps:
        keymap.keymap_items.remove(item)
    _keymaps.clear()
    for handlers, handler in _HANDLERS:
        if handler in handlers:
            handlers.remove(handler)
