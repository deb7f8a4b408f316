"""flap.evolve and flap.cancel: evolve the creature's wing controller, keep every generation.

One operator, two ways (like Blender's extension manager): invoked from the UI it
starts the evolution in a child process and returns at once, a timer following it
(`evolve_session`); under `blender -b`, from a script, or with mode="WAIT", it
evolves in this process and returns when done, printing a line per generation.
Either way the whole run goes into the armature's Text after every generation.
"""

import shutil
import tempfile
from pathlib import Path

import bpy

from ..flap_addon.errors import FlapError, SettingError
from . import evolve_session
from .run_storage import store_record, stored_record
from .scene_rig import ReadsCreature, creature_from_scene, find_armature

MODES = (
    ("AUTO", "Automatic", "In a child process when started from the UI; in this process otherwise"),
    ("WAIT", "Wait", "Evolve in this process and return when done (what `blender -b` does)"),
    ("CHILD_PROCESS", "Child Process", "Evolve in a child process and return at once; Blender stays "
     "responsive and a timer follows the run"),
)


class FLAP_OT_evolve(ReadsCreature, bpy.types.Operator):
    """Evolve flapping flight for the creature with the panel's settings; Esc cancels, keeping the best so far"""

    bl_idname = "flap.evolve"
    bl_label = "Evolve Flight"
    bl_options = {"REGISTER", "UNDO"}

    resume: bpy.props.BoolProperty(
        name="Resume", description="Continue the creature's stored run (its own settings and seed) up to "
        "Generations, instead of starting a new one")
    mode: bpy.props.EnumProperty(name="Mode", items=MODES, default="AUTO", options={"SKIP_SAVE"},
                                 description="Where the evolution runs")

    @classmethod
    def poll(cls, context):
        if evolve_session.current() is not None:
            cls.poll_message_set("Flap is already evolving: cancel that run first (Esc)")
            return False
        return super().poll(context)

    def invoke(self, context, _event):
        return self._run(context, "CHILD_PROCESS" if self.mode == "AUTO" and not bpy.app.background
                         else self.mode)

    def execute(self, context):
        return self._run(context, "WAIT" if self.mode == "AUTO" else self.mode)

    def _run(self, context, mode):
        from ..flap_addon.evolution.run import EvolutionRun

        scratch = Path(tempfile.mkdtemp(prefix="flap-run-"))
        try:
            armature, generations, done, start = self._prepare(context, scratch)
            if mode == "CHILD_PROCESS":
                return self._start_child(armature, scratch, generations, done, start)
            run = EvolutionRun.resume(scratch, threads=0) if self.resume else \
                EvolutionRun.start(scratch, start["spec"], start["settings"], start["seed"])
            return self._evolve_here(context, armature, run, generations)
        except FlapError as error:
            self.report({"ERROR"}, str(error))
            shutil.rmtree(scratch, ignore_errors=True)
            return {"CANCELLED"}
        except BaseException:
            shutil.rmtree(scratch, ignore_errors=True)
            raise

    def _prepare(self, context, scratch):
        """The armature, the generations to reach and done, and what a new run starts from."""
        from ..flap_addon import run_record

        settings = context.scene.flap
        generations = settings.generations
        if self.resume:
            armature = find_armature(context)
            record = stored_record(armature)
            if record is None:
                raise SettingError(f"'{armature.name}' has no stored run to resume: Evolve Flight first")
            done = record["generation"]
            if generations <= done:
                raise SettingError(f"The stored run of '{armature.name}' has {done} generations already: "
                                   f"raise Generations above {done} to continue it")
            run_record.unpack(record, scratch)
            return armature, generations, done, None
        armature, spec = creature_from_scene(context)
        start = {"spec": spec, "settings": settings.run_settings(context), "seed": settings.seed}
        return armature, generations, 0, start

    def _start_child(self, armature, scratch, generations, done, start):
        import json

        from ..flap_addon.evolution.child_run import ChildRun

        arguments = {"resume": True} if start is None else {
            "seed": start["seed"], "creature_file": start["spec"].save(scratch / "creature.npz"),
            "settings_file": _write(scratch / "settings.json", json.dumps(start["settings"].to_dict()))}
        try:
            child = ChildRun.start(scratch, generations, **arguments)
        except OSError as error:
            raise SettingError(f"Cannot start the evolution process: {error}") from error
        # A new run gets its own Text once its first generation is done; the old run's stays.
        text_name = armature.flap_run.name if start is None else None
        evolve_session.begin(child, armature, text_name, generations, done)
        what = f"Resuming '{armature.name}' at generation {done}" if done else f"Evolving '{armature.name}'"
        self.report({"INFO"}, f"{what} to {generations} generations in the background; Esc cancels")
        return {"FINISHED"}

    def _evolve_here(self, context, armature, run, generations):
        from ..flap_addon import run_record

        window_manager = context.window_manager
        fresh = not self.resume
        print(f"Flap: evolving '{armature.name}' to {generations} generations (seed {run.seed})", flush=True)
        window_manager.progress_begin(run.generation, generations)
        try:
            while run.generation < generations:
                stats = run.step()
                print(stats.line(), flush=True)
                record = run_record.pack(run.directory, generations)
                if run.generation == generations:
                    record["ended"] = "finished"
                store_record(armature, record, fresh=fresh)
                fresh = False
                window_manager.progress_update(run.generation)
        finally:
            window_manager.progress_end()
            shutil.rmtree(run.directory, ignore_errors=True)
        champion = run.champion
        self.report({"INFO"}, f"Evolved '{armature.name}' to {run.generation} generations: champion fitness "
                    f"{champion['fitness']:.1f} (generation {champion['generation']}), stored in Text "
                    f"'{armature.flap_run.name}'")
        return {"FINISHED"}


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


class FLAP_OT_cancel(bpy.types.Operator):
    """Stop the evolution now, keeping the best champion so far"""

    bl_idname = "flap.cancel"
    bl_label = "Cancel Evolution"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        if evolve_session.current() is None:
            cls.poll_message_set("Flap is not evolving")
            return False
        return True

    def execute(self, context):
        live = evolve_session.cancel()
        self.report({"INFO"}, f"Cancelled the evolution of '{live.armature_name}' at generation "
                    f"{live.generation}; its champion so far is stored")
        return {"FINISHED"}
