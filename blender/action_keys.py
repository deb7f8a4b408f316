"""Whole F-curves into a new Action at once, on both of Blender's action APIs.

Blender 4.4 made Actions layered: F-curves live in a channelbag, per slot, on a keyframe
strip of a layer (5.0 removed `Action.fcurves`); 4.2 and 4.3 keep them on the Action.
Which one is chosen by what the Action has, not by version number. Keys go in with
`keyframe_points.add(n)` and `foreach_set`, never a `keyframe_insert` per frame.
"""

import bpy
import numpy as np

OWNER_ID_TYPE = "OBJECT"


def _linear() -> int:
    return bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value


def layered(action) -> bool:
    """Blender 4.4 and newer: slots, layers, strips and channelbags."""
    return hasattr(action, "slots") and hasattr(action, "layers")


class ActionKeys:
    """A new Action meant for one object, filled one whole F-curve at a time."""

    def __init__(self, name: str, owner):
        self.action = bpy.data.actions.new(name)
        self.slot = None
        if layered(self.action):
            self.slot = self.action.slots.new(id_type=OWNER_ID_TYPE, name=owner.name)
            strip = self.action.layers.new("Layer").strips.new(type="KEYFRAME")
            self._fcurves_of = strip.channelbag(self.slot, ensure=True)
        else:
            self._fcurves_of = self.action

    def curves(self, data_path: str, frames: np.ndarray, values: np.ndarray, group: str) -> None:
        """One F-curve per column of `values` ((keys, channels), or (channels,) for one key at
        the first frame), keys at `frames`, interpolated linearly."""
        values = np.asarray(values, float)
        if values.ndim == 1:
            values, frames = values[None], np.asarray(frames)[:1]
        keys = len(frames)
        interpolation = [_linear()] * keys
        for index in range(values.shape[1]):
            curve = self._new_curve(data_path, index, group)
            co = np.empty((keys, 2), np.float32)
            co[:, 0], co[:, 1] = frames, values[:, index]
            curve.keyframe_points.add(keys)
            curve.keyframe_points.foreach_set("co", co.ravel())
            curve.keyframe_points.foreach_set("interpolation", interpolation)
            curve.update()

    def _new_curve(self, data_path: str, index: int, group: str):
        fcurves = self._fcurves_of.fcurves
        if self.slot is None:
            return fcurves.new(data_path, index=index, action_group=group)
        if "group_name" in fcurves.bl_rna.functions["new"].parameters:  # 5.0
            return fcurves.new(data_path, index=index, group_name=group)
        curve = fcurves.new(data_path, index=index)  # 4.4 and 4.5: no group argument
        groups = getattr(self._fcurves_of, "groups", None)
        if groups is not None:
            curve.group = groups.get(group) or groups.new(group)
        return curve

    def assign(self, owner) -> None:
        """Make the action the owner's active one (with its slot on 4.4+)."""
        animation = owner.animation_data or owner.animation_data_create()
        animation.action = self.action
        if self.slot is not None:
            animation.action_slot = self.slot


def keep_in_muted_track(owner, action) -> None:
    """Keep `action` (the owner's current one) reachable, unchanged: a fake user and a muted
    NLA track of its own name holding it, unless a track of the owner already holds it."""
    action.use_fake_user = True
    animation = owner.animation_data
    if any(strip.action == action for track in animation.nla_tracks for strip in track.strips):
        return
    slot = getattr(animation, "action_slot", None)
    track = animation.nla_tracks.new()
    track.name = action.name
    strip = track.strips.new(action.name, int(action.frame_range[0]), action)
    if slot is not None and getattr(strip, "action_slot", slot) != slot:
        strip.action_slot = slot
    track.mute = True
