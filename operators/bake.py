"""flap.bake: the armature's stored champion flown again and keyed into a new Action.

The flight is simulated again under the champion's own settings on the creature as it
was evolved (both from the run stored in the .blend), sampled at the scene's frame rate
from its start frame (`RunRecord.bake`), and keyed: the armature object (location
and rotation every frame, scale once), the root bones of wings, head and tail (rotation
every frame, location and scale once) and the creature's other bones at rest (once).
The armature's previous action is kept unchanged and reachable: a fake user and a muted
NLA track named after it. `preview=True` keys a temporary "Flap Preview (…)" action
instead, replaced by the next preview (or bake), with no fake user.

Everything is checked and computed before the scene is touched: a refusal changes nothing.
A flight that failed or exploded in the simulation is refused; one that ended within a
second (the champion fell at once) is keyed, as few frames as it flew, with a warning.
A bake's size is bounded (frames times bodies, Blender's last frame: animation.bake; the
flight's duration by the settings, limits.py). Invoked from the UI, the flight is flown in
a child process (`RunRecord.bake_in_child`) watched from a timer and its channels converted
a chunk of frames a tick, so the UI never waits long, and Esc cancels with nothing keyed;
under `blender -b` and from scripts it runs to the end in `execute`, as before, and pushes
an undo step of its own (`push_own_undo_step`).
"""

from dataclasses import dataclass, field

import bpy
import numpy as np

from ..blender.action_keys import ActionKeys, keep_in_muted_track
from ..blender.refusals import reports_refusals
from ..blender.run_storage import required_record
from ..blender.scene_rig import ReadsCreature, find_armature, skinned_meshes
from ..flap_addon.errors import FlapError, RigError
from ..flap_addon.run_record import RunRecord, continuous

REST_ROTATION = np.array([[1.0, 0.0, 0.0, 0.0]])
KIND = "flap_bake"  # custom property on the actions written here: "flight" or "preview"


def flight_name(armature) -> str:
    return f"Flap Flight ({armature.name})"


def preview_name(armature) -> str:
    return f"Flap Preview ({armature.name})"


POLL_INTERVAL = 0.1  # s between looks at a bake flying in its child process


class FLAP_OT_bake(ReadsCreature, bpy.types.Operator):
    """Fly the stored champion again and bake its flight into a new Action on the armature
    (the previous action is kept, muted, in the NLA)"""

    bl_idname = "flap.bake"
    bl_label = "Bake Flight"
    bl_options = {"REGISTER", "UNDO"}

    preview: bpy.props.BoolProperty(
        name="Preview", default=False, options={"HIDDEN", "SKIP_SAVE"},
        description="Key a temporary preview action instead (replaced by the next preview)")

    @classmethod
    def poll(cls, context):
        if _flying:
            cls.poll_message_set("A bake is flying: wait for it, or press Esc")
            return False
        return super().poll(context)

    @reports_refusals
    def execute(self, context):
        self._report_baked(bake(context, self.preview))
        push_own_undo_step(self)
        return {"FINISHED"}

    def invoke(self, context, event):
        """From the UI: flown in a child process, watched from a timer; Esc cancels. Under
        `blender -b` (no window) as `execute`."""
        if bpy.app.background or context.window is None:
            return self.execute(context)
        return self._start(context)

    @reports_refusals
    def _start(self, context):
        self._job = prepare(context, self.preview)
        self._motion, self._steps = None, None
        self._child = self._job.record.bake_in_child(self._job.fps, self._job.armature_world, self._job.rest,
                                                     self._job.first_frame)
        window_manager = context.window_manager
        self._timer = window_manager.event_timer_add(POLL_INTERVAL, window=context.window)
        window_manager.modal_handler_add(self)
        _flying.append(self)
        context.workspace.status_text_set(f"Flap: flying the champion of '{self._job.armature_name}' again "
                                          "to bake it; Esc cancels")
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC" and event.value == "PRESS":
            self.cancel(context)
            self.report({"INFO"}, "Bake cancelled: nothing was keyed")
            return {"CANCELLED"}
        if event.type != "TIMER" or self._child.running:
            return {"PASS_THROUGH"}
        try:  # the flight is in: its channels a chunk of frames a tick, then the keys at once
            if self._steps is None:
                self._motion = self._child.motion()
                self._steps = channel_steps(self._job, self._motion)
            try:
                next(self._steps)
                return {"PASS_THROUGH"}
            except StopIteration as end:
                self._end(context)
                baked = write_keys(context, self._job, self._motion, end.value)
        except FlapError as error:
            self._end(context)
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        self._report_baked(baked)
        return {"FINISHED"}

    def cancel(self, context):
        """Esc, or Blender ending the operator (a file opened, the window closed): the child
        stopped, nothing keyed (the channels converted so far dropped)."""
        self._end(context)
        self._child.cancel()
        self._steps = None

    def _end(self, context) -> None:
        """The timer, the status text and the flag gone: on every way out of the modal bake."""
        if self._timer is not None:
            context.window_manager.event_timer_remove(self._timer)
            self._timer = None
        if self in _flying:
            _flying.remove(self)
        if context.workspace is not None:
            context.workspace.status_text_set(None)

    def _report_baked(self, baked) -> None:
        for warning in baked.warnings:
            self.report({"WARNING"}, warning)
        self.report({"INFO"}, baked.summary)


_flying: list[FLAP_OT_bake] = []  # the modal bake going on, if any: one at a time


def push_own_undo_step(operator) -> None:
    """An undo step holding what `operator` did, when Blender pushes none for it: an operator
    called from Python (scripts, `blender -b`) never gets one of its own. Without it, undo in
    a reopened file went back over the new Action as if nothing had changed since the last
    step: the Action was freed while the armature kept it (a dangling pointer: the next
    redo crashed Blender, std::bad_optional_access in the issue's runs). Invoked from the UI,
    Blender pushes the operator's step itself."""
    if bpy.app.background or not operator.options.is_invoke:
        bpy.ops.ed.undo_push(message=operator.bl_label)


@dataclass
class Baked:
    action: object
    summary: str
    warnings: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class BakeJob:
    """What a bake takes from the scene, read and checked before anything is flown. The
    armature by name: an undo or a file load during a modal bake replaces its ID."""

    armature_name: str
    record: RunRecord
    fps: float
    armature_world: np.ndarray
    rest: dict[str, np.ndarray]
    first_frame: int
    preview: bool


def bake(context, preview: bool = False) -> Baked:
    """Key the champion's flight on the scene's creature (see the module's docstring)."""
    job = prepare(context, preview)
    motion = job.record.bake(job.fps, job.armature_world, job.rest, first_frame=job.first_frame)
    return key(context, job, motion)


def prepare(context, preview: bool) -> BakeJob:
    """The bake's inputs: the armature, its stored run and its rest pose, the frame rate and
    the first frame; refused (FlapError) if the rig no longer has the evolved bones. The
    bake's limits are checked by `RunRecord.bake` and `bake_in_child` before flying."""
    armature = find_armature(context)
    record = required_record(armature)
    spec = record.creature()
    require_bones(armature, spec)
    context.view_layer.update()  # matrix_world as the object's properties now say
    scene = context.scene
    fps = scene.render.fps / scene.render.fps_base
    rest = {bone: np.array(armature.data.bones[bone].matrix_local) for bone in spec.root_bones().values()}
    return BakeJob(armature.name, record, fps, np.array(armature.matrix_world), rest, scene.frame_start, preview)


def key(context, job: BakeJob, motion) -> Baked:
    """The motion keyed on the job's armature into a new action, all at once; the summary of it."""
    return write_keys(context, job, motion, _to_end(channel_steps(job, motion)))


def channel_steps(job: BakeJob, motion):
    """A generator: the channels to key (its return value), converted CHUNK frames a step
    (the modal bake takes one step a timer tick). It reads the armature once, first, and
    holds no Blender ID between steps."""
    armature = _job_armature(job)
    rig = _RigNow.read(armature)
    return (yield from _channels(rig, motion))


def write_keys(context, job: BakeJob, motion, channels) -> Baked:
    """The channels keyed into a new action on the job's armature (looked up again: it may
    have gone since the bake started); the summary of it."""
    armature = _job_armature(job)
    # Nothing has changed so far; from here on the scene is written.
    scene = context.scene
    frames = job.first_frame + np.arange(motion.frames, dtype=float)
    action = _key(armature, channels, frames, job.preview)
    last = int(frames[-1])
    ends = ""
    if scene.frame_end < last:
        ends = f"; the scene's end frame moved from {scene.frame_end} to {last} to show it all"
        scene.frame_end = last
    champion = job.record.champion()
    settings = champion.settings
    evaluation = motion.evaluation
    fitness = float(evaluation.fitness[0])
    recorded = champion.fitness
    same = "as recorded" if fitness == recorded else f"recorded {recorded!r}"
    if evaluation.airborne[0]:
        state = f"airborne the whole {settings.flight.duration:g} s"
    else:
        state = f"fell to the floor ({settings.flight.floor:g} m) after {motion.flown:.2f} s"
    summary = (f"{'Previewed' if job.preview else 'Baked'} the champion of generation "
               f"{champion.generation} into '{action.name}': {_frames(motion.frames)} "
               f"({int(frames[0])}–{last}) at {motion.fps:g} fps; fitness {fitness:.1f} ({same}); {state}{ends}")
    warnings = _unparented_meshes(context, armature)
    if not evaluation.airborne[0] and motion.flown < SHORT_FLIGHT:
        tipped = f" or it tipped past {settings.flight.tilt_limit:g}°" if settings.flight.tilt_limit > 0 else ""
        warnings.insert(0, f"The champion's flight lasted only {motion.flown:.2f} s (its head reached the floor, "
                           f"{settings.flight.floor:g} m{tipped}): {_frames(motion.frames)} baked. Evolve more "
                           "generations, or Inspect the creature if every flight of the run is this short")
    return Baked(action, summary, warnings)


SHORT_FLIGHT = 1.0  # s: a flight ending sooner is baked with a warning saying so


def _frames(count: int) -> str:
    return f"{count} frame" if count == 1 else f"{count} frames"


def _job_armature(job: BakeJob):
    armature = bpy.data.objects.get(job.armature_name)
    if armature is None or armature.type != "ARMATURE":
        raise RigError(f"Armature '{job.armature_name}' is gone since its bake started: nothing was keyed")
    require_bones(armature, job.record.creature())
    return armature


def _to_end(steps):
    """Run a generator of steps to its end: its return value."""
    while True:
        try:
            next(steps)
        except StopIteration as end:
            return end.value


def require_bones(armature, spec, why: str = "the rig changed since its run (rename the bones back or evolve "
                  "again)") -> None:
    """A RigError unless the armature has every bone of the creature `spec`, saying `why` not."""
    missing = [bone for body in spec.bodies for bone in body.bones if bone not in armature.pose.bones]
    if missing:
        raise RigError(f"Armature '{armature.name}' has no bone {', '.join(repr(b) for b in missing)} of the "
                       f"evolved creature: {why}")


CHUNK = 4000  # frames converted a step: some 0.1 s of the UI's time in a modal bake


@dataclass(frozen=True)
class _RigNow:
    """What the channels are computed from, copied out of the armature: rotation modes, what
    stands between its basis and the world (parent, parent inverse) and its deltas."""

    rotation_mode: str
    bone_modes: dict[str, str]
    to_basis: np.ndarray  # world -> the object's basis: the inverse of matrix_world · matrix_basis⁻¹
    delta_rotation: object  # mathutils.Quaternion: the inverse of the delta rotation
    delta_location: object  # mathutils.Vector
    delta_scale: tuple[float, ...]

    @classmethod
    def read(cls, armature) -> "_RigNow":
        outside = armature.matrix_world @ armature.matrix_basis.inverted()
        return cls(armature.rotation_mode, {bone.name: bone.rotation_mode for bone in armature.pose.bones},
                   np.array(outside.inverted()), _delta_rotation(armature), armature.delta_location.copy(),
                   tuple(armature.delta_scale))


def _channels(rig: _RigNow, motion):
    """Steps (see channel_steps) returning the channels to key: [(data path, group, values
    (frames, n) or one key (n,))]."""
    channels = [(path, "Object Transforms", values)
                for path, values in (yield from _object_channels(rig, motion.armature))]
    for bone in (*motion.bones, *motion.rest_bones):
        mode = rig.bone_modes[bone]
        prefix = f'pose.bones["{bpy.utils.escape_identifier(bone)}"].'
        if bone in motion.bones:
            path, values = yield from _rotation_channels(mode, motion.bones[bone])
        else:  # at rest: one key
            path, values = _to_end(_rotation_channels(mode, REST_ROTATION))
            values = values[0]
        channels += [(prefix + path, bone, values), (prefix + "location", bone, np.zeros(3)),
                     (prefix + "scale", bone, np.ones(3))]
    return channels


def _key(armature, channels, frames, preview: bool):
    """The new action, keyed and made the armature's, the previous one kept aside."""
    name = preview_name(armature) if preview else flight_name(armature)
    _set_aside_previous(armature, name if preview else None)
    keys = ActionKeys(name, armature)
    for data_path, group, values in channels:
        keys.curves(data_path, frames, values, group)
    action = keys.action
    action[KIND] = "preview" if preview else "flight"
    action.use_fake_user = not preview
    keys.assign(armature)
    return action


def _set_aside_previous(armature, preview: str | None) -> None:
    """Keep the armature's current action reachable; drop Flap's own previews."""
    animation = armature.animation_data
    current = animation.action if animation is not None else None
    if current is not None and current.get(KIND) == "preview":
        animation.action = None
        bpy.data.actions.remove(current)
    elif current is not None:
        keep_in_muted_track(armature, current)
    stale = bpy.data.actions.get(preview) if preview else None
    if stale is not None and stale.get(KIND) == "preview":
        bpy.data.actions.remove(stale)  # the last preview, no longer active: replaced


def _object_channels(rig: _RigNow, world: np.ndarray):
    """Steps returning (data path, (frames, channels)) for the armature object, in its rotation mode.

    The world matrices are taken back through the object's parent and parent inverse
    (whatever stands between its basis and the world now) and its delta transforms.
    """
    from mathutils import Matrix

    locations, rotations, scales = [], [], []
    for frame, matrix in enumerate(rig.to_basis @ world):
        if frame and not frame % CHUNK:
            yield
        location, rotation, scale = Matrix(matrix.tolist()).decompose()
        locations.append(location - rig.delta_location)
        rotations.append(rig.delta_rotation @ rotation)
        scales.append([s / d if d else s for s, d in zip(scale, rig.delta_scale)])
    quaternions = np.array([list(q) for q in rotations])
    return [("location", np.array(locations)),
            (yield from _rotation_channels(rig.rotation_mode, quaternions)),
            ("scale", np.array(scales[0]))]


def _delta_rotation(obj):
    """The inverse of the object's delta rotation, to take off a basis rotation (delta · own)."""
    if obj.rotation_mode == "QUATERNION":
        delta = obj.delta_rotation_quaternion.copy()
    else:
        delta = obj.delta_rotation_euler.to_quaternion()
    return delta.inverted()


def _rotation_channels(mode: str, quaternions: np.ndarray):
    """Steps returning (data path, values) for rotations given as quaternions (frames, 4), in
    `mode`, continuous from frame to frame (quaternion signs, Euler turns, axis-angle signs)."""
    from mathutils import Quaternion

    quaternions = continuous(quaternions)
    if mode == "QUATERNION":
        return "rotation_quaternion", quaternions
    values, previous = [], None
    for frame, q in enumerate(quaternions):
        if frame and not frame % CHUNK:
            yield
        if mode == "AXIS_ANGLE":
            axis, angle = Quaternion(q).to_axis_angle()
            values.append([angle, *axis])
        else:
            previous = Quaternion(q).to_euler(mode, *([previous] if previous is not None else []))
            values.append(list(previous))  # the turn nearest the frame before
    return ("rotation_axis_angle" if mode == "AXIS_ANGLE" else "rotation_euler"), np.array(values)


def _unparented_meshes(context, armature) -> list[str]:
    """Warnings for meshes the armature deforms that would not follow its flight path."""
    warnings = []
    for mesh in skinned_meshes(context, armature):
        parent = mesh.parent
        while parent is not None and parent != armature:
            parent = parent.parent
        if parent is None:
            warnings.append(f"Mesh '{mesh.name}' is deformed by '{armature.name}' but not parented to it: it "
                            "will flap in place instead of following the flight (parent it to the armature, "
                            "Keep Transform)")
    return warnings


CLASSES = (FLAP_OT_bake,)
