"""`make demo`: the paper creature from an empty scene to a MuJoCo model and back.

Adds the creature with the real extension, inspects it, exports its model, loads
that file in MuJoCo and prints the summary.
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tools.blender_session import enable_extension  # noqa: E402  (needs the root on sys.path)

import bpy  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

OUT = ROOT / "out" / "demo"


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
    print(f"\nFiles in {OUT.relative_to(ROOT)}: " + ", ".join(sorted(p.name for p in OUT.iterdir())))


if __name__ == "__main__":
    main()
