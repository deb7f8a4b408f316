"""`python -m flap_addon bench`, second part: what an animator waits for, timed.

Inspect Creature on dense meshes (the engine's share: mass properties, the creature's build
and its inspection; Blender's own reading of the mesh is not in it) and Cancel of an evolution
in its child process. The tests once bounded these in wall-clock seconds, which a loaded
machine failed; they count work now (tests/line_count.py), and the times are printed here,
never judged. Each round times every case once, so a burst of load hits all alike; times are
medians over rounds.
"""

import dataclasses
import functools
import os
import statistics
import tempfile
import time
import timeit
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .. import presets
from ..creature.build import CreatureSettings
from ..creature.mass_properties import closed_triangles, shell_properties, solid_properties
from ..creature.paper_creature import paper_rig
from ..evolution.child_run import ChildRun
from ..rig import Rig, SkinnedMesh, creature, inspection
from ..run_record import RunRecord

POLL = 0.02  # s between looks at a child's run directory


def subdivided(mesh: SkinnedMesh) -> SkinnedMesh:
    """Each triangle cut into four at its edges' midpoints, shared by neighbours: the same surface
    in four times the triangles, as Blender's simple subdivision makes it. A midpoint takes the
    weights of its edge's first vertex (each of the paper creature's boxes follows one bone)."""
    triangles = mesh.triangles
    edges = np.sort(triangles[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, edge_of = np.unique(edges, axis=0, return_inverse=True)
    a, b, c = triangles.T
    ab, bc, ca = (len(mesh.vertices) + edge_of.reshape(-1, 3)).T
    quartered = np.stack([np.stack(corners, 1) for corners in ([a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca])],
                         1).reshape(-1, 3)
    # Each midpoint's weight triples: those of its edge's first vertex, gathered from the triples sorted by vertex.
    order = np.argsort(mesh.weight_vertex, kind="stable")
    weighted = mesh.weight_vertex[order]
    first = np.searchsorted(weighted, unique[:, 0], "left")
    counts = np.searchsorted(weighted, unique[:, 0], "right") - first
    copied = order[np.repeat(first, counts) + np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)]
    midpoints = len(mesh.vertices) + np.repeat(np.arange(len(unique)), counts)
    return dataclasses.replace(
        mesh, vertices=np.concatenate([mesh.vertices, mesh.vertices[unique].mean(axis=1)]), triangles=quartered,
        weight_vertex=np.concatenate([mesh.weight_vertex, midpoints]),
        weight_bone=np.concatenate([mesh.weight_bone, mesh.weight_bone[copied]]),
        weight_value=np.concatenate([mesh.weight_value, mesh.weight_value[copied]]))


def dense_paper_rig(levels: int) -> Rig:
    """The paper creature's rig with its mesh subdivided `levels` times (4^levels its 488 triangles)."""
    rig = paper_rig()
    mesh = rig.meshes[0]
    for _ in range(levels):
        mesh = subdivided(mesh)
    return dataclasses.replace(rig, meshes=(mesh,))


def run_interactive_bench(quick: bool = False) -> None:
    rounds = 1 if quick else 3
    print(f"\nWhat an animator waits for (medians of {rounds} interleaved rounds; load average "
          f"{os.getloadavg()[0]:.1f} at the start)")
    _inspect_bench(range(4) if quick else range(6), rounds)
    _cancel_bench(rounds)


def _inspect_bench(levels: range, rounds: int) -> None:
    settings = presets.settings("paper").creature
    rigs = {level: dense_paper_rig(level) for level in levels}
    cases: dict[tuple[int, str], Callable[[], object]] = {}
    for level, rig in rigs.items():
        mesh = rig.meshes[0]
        cases[level, "closed_triangles"] = functools.partial(closed_triangles, mesh.triangles)
        cases[level, "solid_properties"] = functools.partial(solid_properties, mesh.vertices, mesh.triangles,
                                                             settings.density)
        cases[level, "shell_properties"] = functools.partial(shell_properties, mesh.vertices, mesh.triangles,
                                                             settings.density, settings.shell_thickness)
        cases[level, "inspect"] = functools.partial(_inspected, rig, settings)
    times: dict[tuple[int, str], list[float]] = {key: [] for key in cases}
    for _ in range(rounds):
        for key, case in cases.items():
            times[key].append(timeit.timeit(case, number=1))
    print("\nInspect Creature, the engine's share, on the paper creature subdivided (Blender's simple "
          "subdivision;\nreading the evaluated mesh out of Blender is not in it). Mass properties: the whole "
          "mesh as one solid or shell;\ninspect: rig.creature (roles, bodies, mass, drag triangles) and "
          "rig.inspection, what flap.inspect asks of the engine:")
    names = ("closed_triangles", "solid_properties", "shell_properties", "inspect")
    print(f"  {'level':>5} {'triangles':>9}" + "".join(f"{name:>18}" for name in names) + f"{'inspect/triangle':>18}")
    for level, rig in rigs.items():
        triangles = len(rig.meshes[0].triangles)
        median = {name: statistics.median(times[level, name]) for name in names}
        print(f"  {level:>5} {triangles:>9}" + "".join(f"{median[name] * 1000:>15.1f} ms" for name in names)
              + f"{median['inspect'] / triangles * 1e6:>15.2f} µs")
    print(f"  headline at level {max(rigs)}: {_inspected(rigs[max(rigs)], settings)[0]}")


def _inspected(rig: Rig, settings: CreatureSettings) -> list[str]:
    return inspection(creature(rig, settings))


def _cancel_bench(rounds: int) -> None:
    """ChildRun.cancel on a running evolution (after its first generation), then the run packed
    as flap.cancel stores it in the .blend: what Esc costs the UI thread."""
    settings_file = presets.PRESETS_DIR / "quick.json"
    cancels: list[float] = []
    packs: list[float] = []
    codes: set[int] = set()
    with tempfile.TemporaryDirectory() as scratch:
        for round_ in range(rounds):
            directory = Path(scratch) / f"run{round_}"
            child = ChildRun.start(directory, 10_000, settings_file=settings_file, seed=1, threads=1)
            try:
                while not (directory / "history.csv").exists():
                    if not child.running:
                        raise RuntimeError(f"the evolution child ended early: {child.describe_end()}")
                    time.sleep(POLL)
            except BaseException:
                child.cancel()
                raise
            cancels.append(timeit.timeit(child.cancel, number=1))
            codes.add(child.process.wait())  # reaped already: its exit code
            packs.append(timeit.timeit(functools.partial(_packed, directory), number=1))
    print(f"\nCancel of a running evolution (quick preset, {rounds} children, each after its first generation):"
          f"\n  ChildRun.cancel, from the call to the child reaped: median {statistics.median(cancels) * 1000:.1f} ms, "
          f"slowest {max(cancels) * 1000:.1f} ms;\n  exit codes {sorted(codes)} (-15: SIGTERM; -9: killed "
          f"after its grace);\n  the run packed for the .blend (RunRecord.pack, dumps): median "
          f"{statistics.median(packs) * 1000:.1f} ms")


def _packed(directory: Path) -> str:
    return RunRecord.pack(directory, 10_000, "cancelled").dumps()
