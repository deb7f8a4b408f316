"""An armature's evolution run, kept in the .blend as a Text datablock.

The Text holds `flap_addon.run_record`'s JSON (champion, history, checkpoint,
creature): readable in the Text Editor, saved with the file, no pickle. The
armature points at it (`Object.flap_run`), so a rename of either keeps the link.
Both ways of evolving store through `store_run`: in this process (flap.evolve
waiting) and in a child process (`live_run`).
"""

import bpy

from ..flap_addon.errors import SettingError
from ..flap_addon.run_record import RunRecord


def new_text_name(armature_name: str) -> str:
    return f"Flap Run: {armature_name}"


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
    """The armature's run record, or a SettingError saying it has none."""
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
    if text is None or text.library is not None:
        if armature is None:
            return None
        text = bpy.data.texts.new(new_text_name(armature.name))
        text.use_fake_user = True  # a Text has no other user: kept in the file even unlinked
    text.from_string(record.dumps())
    if armature is not None and armature.flap_run != text:
        armature.flap_run = text
    return text
