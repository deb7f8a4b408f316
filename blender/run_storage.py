"""An armature's evolution run, kept in the .blend as a Text datablock.

The Text holds `flap_addon.run_record`'s JSON (champion, history, checkpoint,
creature): readable in the Text Editor, saved with the file, no pickle. The
armature points at it (`Object.flap_run`), so a rename of either keeps the link.
Both ways of evolving store through `store_run`: in this process (flap.evolve
waiting) and in a child process (`live_run`).

The file must be able to save both: the Text is always local, and the armature local
or a library override (whose `flap_run` is saved as an override). An armature linked
from another .blend is read from there again on every load, losing a run or keys put
on it here: Flap refuses it (`require_saved_here`).
"""

import bpy

from ..flap_addon.errors import SettingError
from ..flap_addon.run_record import RunRecord


def new_text_name(armature_name: str) -> str:
    return f"Flap Run: {armature_name}"


def require_saved_here(armature) -> None:
    """A SettingError if a run or keys on the armature would not be saved with this file."""
    if armature.library is not None:
        raise SettingError(f"Armature '{armature.name}' is linked from '{armature.library.filepath}': a run or "
                           "keys on it would not be saved in this file. Make it a library override first "
                           "(Object ▸ Library Override ▸ Make), or evolve it in its own file")


_parsed: dict = {}  # the last record read: (Text name, hash of its text) -> RunRecord


def stored_record(armature) -> RunRecord | None:
    """The armature's run record, None if it has none; a SettingError if the text is damaged.
    Parsed again only when the text changed: the panels ask on every redraw."""
    text = armature.flap_run
    if text is None:
        return None
    body = text.as_string()
    key = (text.name, hash(body))
    if key not in _parsed:
        record = RunRecord.loads(body, where=f"Text '{text.name}'")
        _parsed.clear()
        _parsed[key] = record
    return _parsed[key]


def required_record(armature) -> RunRecord:
    """The armature's run record to key it from, or a SettingError saying it has none (or that
    its keys would not be saved here)."""
    require_saved_here(armature)
    record = stored_record(armature)
    if record is None:
        raise SettingError(f"Armature '{armature.name}' has no stored evolution run: evolve it first "
                           "(Flap ▸ Evolve Flight)")
    return record


def store_run(armature, record: RunRecord, text=None):
    """Write the record into the run's Text `text` (a new Text when None, or when it is linked
    from another .blend and would not be saved), and make it the armature's run; returns the
    Text. A new run gets a Text of its own, so the armature's previous run stays in the file.
    With the armature gone (None: deleted during the run) only the run's own Text is written,
    if any."""
    if armature is not None:
        require_saved_here(armature)
    if text is None or text.library is not None:
        if armature is None:
            return None
        text = bpy.data.texts.new(new_text_name(armature.name))
        text.use_fake_user = True  # a Text has no other user: kept in the file even unlinked
    text.from_string(record.dumps())
    if armature is not None and armature.flap_run != text:
        armature.flap_run = text
    return text
