"""`make demo`: the paper creature from an empty scene to evolved flight.

Adds the creature with the real extension, inspects it, exports its model, loads
that file in MuJoCo and prints the summary; then evolves the exported creature
with the engine's command line (preset `quick`) and replays the champion; last, bakes
the shipped example champion onto a fresh creature (out/demo/example_flight.blend).
"""

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import bpy  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from tools.blender_session import enable_extension  # noqa: E402  (needs the root on sys.path)

OUT = ROOT / "out" / "demo"
GENERATIONS = 60


def main() -> None:
    enable_extension()
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.flap.add_creature()
    bpy.ops.flap.inspect()
    OUT.mkdir(parents=True, exist_ok=True)
    xml = OUT / "paper_creature.xml"
    bpy.ops.flap.export_mjcf(filepath=str(xml))

    model = mujoco.MjModel.from_xml_path(str(xml))
    drag = np.load(xml.with_suffix("").with_name(xml.stem + ".drag.npz"))
    print(f"\nMuJoCo loaded {xml.relative_to(ROOT)}: {model.nbody - 1} bodies, {model.njnt} joints, "
          f"{model.nu} servos")
    for body in range(1, model.nbody):
        name = model.body(body).name
        print(f"  {name:<11} {model.body_mass[body]:7.3f} kg  {len(drag[name + '/areas']):5d} drag triangles "
              f"({drag[name + '/areas'].sum():.3f} m²)")
    print(f"  total       {model.body_mass.sum():7.3f} kg")
    for joint in range(1, model.njnt):
        low, high = np.degrees(model.jnt_range[joint])
        print(f"  joint {model.joint(joint).name:<19} axis {np.round(model.jnt_axis[joint], 3)} "
              f"range {low:+.0f}°..{high:+.0f}°")
    evolve(xml.with_suffix("").with_name(xml.stem + ".creature.npz"))
    bake_example()
    print(f"\nFiles in {OUT.relative_to(ROOT)}: " + ", ".join(sorted(p.name for p in OUT.iterdir())))


def evolve(creature: Path) -> None:
    """The exported creature through the engine's command line, as a farm job would run it."""
    run = OUT / "evolution"
    shutil.rmtree(run, ignore_errors=True)
    engine = [sys.executable, "-m", "flap_addon"]
    print(f"\n{' '.join(engine[1:])} evolve --preset quick --generations {GENERATIONS} --seed 1 ...")
    subprocess.run(engine + ["evolve", "--preset", "quick", "--generations", str(GENERATIONS), "--seed", "1",
                             "--creature", str(creature), "--out", str(run)], cwd=ROOT, check=True)
    subprocess.run(engine + ["replay", str(run), "--out", str(run / "trace.csv")], cwd=ROOT, check=True)
    print(f"Run in {run.relative_to(ROOT)}: history.csv (a row a generation), champion.json (genome, "
          "settings, fitness), checkpoint.npz (resume with --resume), trace.csv (the champion's flight)")


def bake_example() -> None:
    """The shipped champion (presets/champions/) baked onto a fresh creature, no evolving."""
    print("\nflap.load_example_champion(): the shipped champion, baked")
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.flap.load_example_champion()
    blend = OUT / "example_flight.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    print(f"Saved {blend.relative_to(ROOT)}: open it and press Play")


if __name__ == "__main__":
    main()
