"""The evolution going on in this Blender (at most one): followed, stored, cancelled.

Interactive runs are a child process (`flap_addon.run_record.evolve_in_child`): its
interpreter never competes with Blender's UI for the GIL, and a crash in it is reported
here, not suffered. A `bpy.app.timers` callback (`tick`) reads the run directory the
child writes, and after every generation copies the whole run into the armature's Text
(`run_storage.store_run`), so the .blend holds it even if Blender dies next. Esc cancels
it (a keymap item for flap.cancel). A timer that raises is dropped without a word, so
`tick` never does: whatever goes wrong ends the run, says why, and keeps what was stored.
When it ends, its champion's flight quality is measured (`flight_quality`: the timer's one
long step, a second or two for a 20 s flight).

Nothing here holds a Blender ID between ticks (undo and file loads replace them): the
armature and the Text are found again each time by their session id (`ID.session_uid`,
kept through renames and undo steps), so renaming either during the run changes
nothing. Opening another file stops the run, so nothing is ever written into the
wrong file. No modal operator runs meanwhile, so autosave and saving go on as usual.
"""

import shutil
import time

import bpy

from ..flap_addon.errors import FlapError
from ..flap_addon.run_record import RunRecord
from .flight_quality import measure_flight
from .run_storage import store_run

POLL_INTERVAL = 0.2  # s between looks at the run directory


class LiveRun:
    """An evolution in a child process, seen from Blender."""

    def __init__(self, child, armature, text, generations: int, done: int, preparing: str | None = None):
        self.child = child
        self._armature = (armature.session_uid, armature.name)
        self._text = (text.session_uid, text.name) if text is not None else None  # None: no Text yet
        self.generations, self.resumed_at = generations, done
        self.history = []  # every generation of the run, those before a resume included
        self.record = None  # the last RunRecord stored, written again after an undo
        self.started = time.monotonic()
        self.ended = None  # how the run ended, in words, once it has
        self._preparing = preparing  # what the child does before its first generation, in words

    @property
    def preparing(self) -> str | None:
        """What the child does until its first generation is in (None: nothing to say)."""
        return None if self.history else self._preparing

    def armature(self):
        """The run's armature as it is now (renamed or not), None if it is gone."""
        found = _find(bpy.data.objects, self._armature)
        if found is not None:
            self._armature = (found.session_uid, found.name)
        return found

    @property
    def armature_name(self) -> str:
        """Its name now, or the last it had."""
        self.armature()
        return self._armature[1]

    def text(self):
        """The run's Text as it is now, None before the first generation or if an undo took it away."""
        found = _find(bpy.data.texts, self._text)
        if found is not None:
            self._text = (found.session_uid, found.name)
        return found

    def store(self, record: RunRecord) -> None:
        """The record into the run's Text (a new one if it has none), the armature pointing at it."""
        text = store_run(self.armature(), record, self.text())
        if text is not None:
            self._text = (text.session_uid, text.name)
        self.record = record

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


def _find(blend_data, known):
    """The ID of `blend_data` with the session id of `known` (session id, last name): by its
    last name first, else by looking through them all."""
    if known is None:
        return None
    uid, name = known
    named = blend_data.get(name)
    if named is not None and named.session_uid == uid:
        return named
    return next((item for item in blend_data if item.session_uid == uid), None)


_live: LiveRun | None = None


def current() -> LiveRun | None:
    """The live run, or None."""
    return _live


class WaitsForTheLiveRun:
    """Poll for operators that would store a run on a creature while one is evolving: refused
    until it ends (then the next poll in the operator's bases decides)."""

    @classmethod
    def poll(cls, context):
        if current() is not None:
            cls.poll_message_set("Flap is already evolving: cancel that run first (Esc)")
            return False
        return super().poll(context)


def begin(child, armature, text, generations: int, done: int, preparing: str | None = None) -> LiveRun:
    """Follow `child`, storing into the Text `text` (None: a new Text at the first generation);
    `preparing` says what it does before that, shown until then."""
    global _live
    _live = LiveRun(child, armature, text, generations, done, preparing)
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
    try:
        running = live.child.running  # read first: whatever it wrote before it ended is read below
        fresh = live.child.new_generations()
        live.history.extend(fresh)
        if fresh:
            print(f"Flap: {live.armature_name}: generation {live.generation}/{live.generations}, "
                  f"best {fresh[-1]['best']:.1f}", flush=True)
        if running:
            if fresh:
                _store_directory(live)
            _redraw(plot=bool(fresh))
            return POLL_INTERVAL
        ended = "finished" if live.child.returncode == 0 else live.child.describe_end()
    except Exception as error:  # anything at all: the run ends, saying why
        _end(live, _failure(error), readable=False)
        return None
    _end(live, ended)
    return None


def cancel() -> LiveRun | None:
    """Stop the live run now; what finished is stored and kept."""
    live = _live
    if live is None:
        return None
    live.child.cancel()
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


def _failure(error: Exception) -> str:
    """How a run ends that Blender could not follow (a run file it cannot read, say), in words."""
    detail = str(error) if isinstance(error, FlapError) else f"{type(error).__name__}: {error}"
    return f"stopped: Flap could not follow the run ({detail})"


def _end(live: LiveRun, how: str, readable: bool = True) -> None:
    """The run's last state into its Text, with how it ended (the panel says so, also after
    the file is saved and opened again). When the run's files cannot be read (`readable`
    False, or found so here), the Text keeps the last generations stored, with how it ended."""
    global _live
    _live = None  # first: whatever happens below, Flap is no longer evolving
    if live.child.running:
        live.child.cancel()  # a run Blender cannot follow must not go on unseen
    live.child.close()
    if readable:
        try:
            live.history.extend(live.child.new_generations())  # what it wrote before it stopped
            if live.history:
                _store_directory(live, how)
        except Exception as error:  # anything at all: what was stored stays, with why it ended
            how, readable = _failure(error), False
    if not readable and live.record is not None:
        live.store(live.record.with_ended(how))
    live.ended = how
    if readable and live.record is not None:
        measure_flight(live.armature(), live.record)  # the champion it ended with, once
    if readable and (live.text() is not None or not live.history):
        shutil.rmtree(live.child.directory, ignore_errors=True)  # all of it is in the Text now
    else:
        how += f"; its files are in {live.child.directory}"
    message = f"Flap: the evolution of '{live.armature_name}' {how} at generation {live.generation}"
    print(message, flush=True)
    # An undo step holding the stored run: undoing a later edit comes back here, not to
    # the file as it was before the run.
    bpy.ops.ed.undo_push(message=message[:60])
    _redraw()


def _store_directory(live: LiveRun, ended: str | None = None) -> None:
    """The run directory, whole, into the run's Text (made anew if an undo removed it)."""
    try:
        record = RunRecord.pack(live.child.directory, live.generations, ended)
    except FileNotFoundError:  # the child has not written its first generation yet
        return
    live.store(record)


def restore_after_undo() -> None:
    """An undo put back an older Text (or none): write the live run's newest stored state again."""
    if _live is not None and _live.record is not None:
        _live.store(_live.record)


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
