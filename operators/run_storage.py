"""An armature's evolution run, kept in the .blend as a Text datablock.

The Text holds `flap_addon.run_record`'s JSON (champion, history, checkpoint,
creature): readable in the Text Editor, saved with the file, no pickle. The
armature points at it (`Object.flap_run`), so a rename of either keeps the link.
"""

import bpy


def text_name(armature_name: str) -> str:
    return f"Flap Run: {armature_name}"


def stored_record(armature) -> dict | None:
    """The armature's run record, None if it has none; a SettingError if the text is damaged."""
    from ..flap_addon import run_record
    text = armature.flap_run
    if text is None:
        return None
    return run_record.loads(text.as_string(), where=f"Text '{text.name}'")


def store_record(armature, record: dict, fresh: bool = False):
    """Write the record into the armature's Text (a new one when `fresh`, keeping the old run's)."""
    from ..flap_addon import run_record
    text = None if fresh else armature.flap_run
    if text is None:
        text = bpy.data.texts.new(text_name(armature.name))
        text.use_fake_user = True  # a Text has no other user: kept in the file even unlinked
        armature.flap_run = text
    text.from_string(run_record.dumps(record))
    return text
