"""flap.evolve and flap.cancel: evolve the creature's wing controller, keep every generation.

One operator, two ways (like Blender's extension manager): invoked from the UI it
starts the evolution in a child process and returns at once, a timer following it
(`blender.live_run`); under `blender -b`, from a script, or with mode="WAIT", it
evolves in this process and returns when done, printing a line per generation.
With Run On: Ray Cluster the child flies its generations on the cluster (`blender.farm`),
checked before anything starts; only the child can, as Blender's Python has no Ray.
Either way the whole run goes into the armature's Text after every generation
(`blender.run_storage.store_run`).
"""

import shutil
import tempfile
from pathlib import Path

import bpy

from ..blender import live_run
from ..blender.farm import ray_cluster
from ..blender.flight_quality import measure_flight
from ..blender.refusals import reports_refusals
from ..blender.run_storage import require_saved_here, store_run, stored_record
from ..blender.scene_rig import ReadsCreature, creature_from_scene, find_armature
from ..flap_addon.errors import SettingError
from ..flap_addon.run_record import EvolutionHere, NewRun, evolve_in_child

MODES = (
    ("AUTO", "Automatic", "In a child process when started from the UI; in this process otherwise"),
    ("WAIT", "Wait", "Evolve in this process and return when done (what `blender -b` does)"),
    ("CHILD_PROCESS", "Child Process", "Evolve in a child process and return at once; Blender stays "
     "responsive and a timer follows the run"),
)


class FLAP_OT_evolve(live_run.WaitsForTheLiveRun, ReadsCreature, bpy.types.Operator):
    """Evolve flapping flight for the creature with the panel's settings; Esc cancels, keeping the best so far"""

    bl_idname = "flap.evolve"
    bl_label = "Evolve Flight"
    bl_options = {"REGISTER", "UNDO"}

    resume: bpy.props.BoolProperty(
        name="Resume", description="Continue the creature's stored run (its own settings and seed) up to "
        "Generations, instead of starting a new one")
    mode: bpy.props.EnumProperty(name="Mode", items=MODES, default="AUTO", options={"SKIP_SAVE"},
                                 description="Where the evolution runs")

    def invoke(self, context, _event):
        return self._run(context, "CHILD_PROCESS" if self.mode == "AUTO" and not bpy.app.background
                         else self.mode)

    def execute(self, context):
        return self._run(context, "WAIT" if self.mode == "AUTO" else self.mode)

    @reports_refusals
    def _run(self, context, mode):
        if context.scene.flap.run_on == "RAY" and mode != "CHILD_PROCESS":
            raise SettingError("Run On: Ray Cluster evolves in a child process, as Evolve Flight from the sidebar "
                               "does: from a script ask for mode='CHILD_PROCESS', or run the command line's "
                               "`evolve --ray ADDRESS`")
        cluster = ray_cluster(context)
        scratch = Path(tempfile.mkdtemp(prefix="flap-run-"))
        try:
            armature, generations, done, new = self._prepare(context, scratch)
            if mode == "CHILD_PROCESS":  # the child's directory from here on, removed when its run ends
                return self._start_child(armature, scratch, generations, done, new, cluster)
        except BaseException:
            shutil.rmtree(scratch, ignore_errors=True)
            raise
        try:
            if new is not None and new.preparing is not None:  # EvolutionHere does it before it returns
                print(f"Flap: '{armature.name}', before generation 1: {new.preparing}", flush=True)
            return self._evolve_here(context, armature, EvolutionHere(scratch, generations, new), generations)
        finally:
            shutil.rmtree(scratch, ignore_errors=True)  # all of it is in the Text

    def _prepare(self, context, scratch):
        """The armature, the generations to reach and done, and what a new run starts from
        (None when resuming: the stored run is unpacked into `scratch`)."""
        settings = context.scene.flap
        generations = settings.generations
        armature = find_armature(context)
        require_saved_here(armature)
        if self.resume:
            record = stored_record(armature)
            if record is None:
                raise SettingError(f"'{armature.name}' has no stored run to resume: Evolve Flight first")
            done = record.generation
            if generations <= done:
                raise SettingError(f"The stored run of '{armature.name}' has {done} generations already: "
                                   f"raise Generations above {done} to continue it")
            record.unpack(scratch)
            return armature, generations, done, None
        armature, spec = creature_from_scene(context)
        return armature, generations, 0, NewRun(spec, settings.run_settings(context), settings.seed)

    def _start_child(self, armature, scratch, generations, done, new, cluster):
        try:
            child = evolve_in_child(scratch, generations, new, cluster)
        except OSError as error:
            raise SettingError(f"Cannot start the evolution process: {error}") from error
        # A new run gets its own Text once its first generation is done; the old run's stays.
        live_run.begin(child, armature, armature.flap_run if new is None else None, generations, done,
                       new.preparing if new is not None else None)
        what = f"Resuming '{armature.name}' at generation {done}" if done else f"Evolving '{armature.name}'"
        where = "in the background" if cluster is None else f"on the Ray cluster at {cluster.address}"
        self.report({"INFO"}, f"{what} to {generations} generations {where}; Esc cancels")
        return {"FINISHED"}

    def _evolve_here(self, context, armature, evolution, generations):
        window_manager = context.window_manager
        # A new run gets its own Text; a resumed one goes on in its run's.
        text = armature.flap_run if self.resume else None
        print(f"Flap: evolving '{armature.name}' to {generations} generations (seed {evolution.seed})", flush=True)
        window_manager.progress_begin(evolution.generation, generations)
        try:
            for line, record in evolution:
                print(line, flush=True)
                text = store_run(armature, record, text)
                window_manager.progress_update(evolution.generation)
        finally:
            window_manager.progress_end()
        measure_flight(armature, record)
        champion = record.champion()
        self.report({"INFO"}, f"Evolved '{armature.name}' to {evolution.generation} generations: champion fitness "
                    f"{champion.fitness:.1f} (generation {champion.generation}), stored in Text '{text.name}'")
        return {"FINISHED"}


class FLAP_OT_cancel(bpy.types.Operator):
    """Stop the evolution now, keeping the best champion so far"""

    bl_idname = "flap.cancel"
    bl_label = "Cancel Evolution"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        if live_run.current() is None:
            cls.poll_message_set("Flap is not evolving")
            return False
        return True

    def execute(self, context):
        live = live_run.cancel()
        self.report({"INFO"}, f"Cancelled the evolution of '{live.armature_name}' at generation "
                    f"{live.generation}; its champion so far is stored")
        return {"FINISHED"}


CLASSES = (FLAP_OT_evolve, FLAP_OT_cancel)
