"""Building a creature gives the same bits down every code path of this machine, as a flight does
(test_portable_math.py): the flight starts from the spec, and one last bit of an inertia grows
into another flight within seconds. Measured: OpenBLAS's AVX-512 (SkylakeX) kernels built a
paper creature whose inertias, centres of mass, normals and centroids differed in their last
bits from its Haswell and Prescott kernels', and three recorded flights failed.

Each creature is built in child processes under OpenBLAS's other kernels and with numpy's SIMD
extensions turned off, and every array and number of the spec must come out identical.
"""

import dataclasses
import json
import pickle
import subprocess
import sys

import numpy as np
import pytest

from flap_addon import presets
from flap_addon.creature import portable_linalg
from flap_addon.creature.build import CreatureSettings, build_creature
from flap_addon.creature.paper_creature import paper_rig
from flap_addon.evolution.child_run import child_environment
from tests.engine.test_build import rotation_about, transformed
from tests.engine.test_portable_math import other_paths_of_this_machine

BUILDS = """
import pickle, sys
from flap_addon.creature.build import build_creature
with open(sys.argv[1], "rb") as stream:
    creatures = pickle.load(stream)
for index, (rig, settings) in enumerate(creatures):
    build_creature(rig, settings).save(f"{sys.argv[2]}/{index}.npz")
"""

PATHS = {"native": {}, "Haswell": {"OPENBLAS_CORETYPE": "Haswell"}, "Prescott": {"OPENBLAS_CORETYPE": "Prescott"},
         "no SIMD": other_paths_of_this_machine()}


def odd_rig():
    """The paper creature turned and moved off the axes (its torso's long axis now found by its
    inertia's principal axes), two triangles punched out of its torso (caps) and the wings' lower
    faces gone (open sheets: shells)."""
    rig = paper_rig()
    mesh = rig.meshes[0]
    bone = np.full(len(mesh.vertices), -1)
    bone[mesh.weight_vertex] = mesh.weight_bone
    index = rig.bone_index()
    roles = bone[mesh.triangles]
    heights = mesh.vertices[mesh.triangles, 2]
    wing = np.isin(roles, [index["wing.L"], index["wing.R"]]).all(axis=1) & (heights == -0.005).all(axis=1)
    torso_top = (roles == index["body"]).all(axis=1) & (heights == 0.055).all(axis=1)
    removed = np.concatenate([np.flatnonzero(wing), np.flatnonzero(torso_top)[:2]])
    rig = dataclasses.replace(rig, name="TurnedOpenWingedRig",
                              meshes=(dataclasses.replace(mesh, triangles=np.delete(mesh.triangles, removed, 0)),))
    return transformed(rig, rotation_about([1, 2, 3], 0.7), np.array([3.0, -2.0, 5.0]), scale=1.3)


def creatures():
    return [(paper_rig(), presets.settings("default").creature),  # the built-in creature the champions fly
            (odd_rig(), CreatureSettings(mass_model="auto", physical_span=1.5))]


def build_in_a_child(rigs_path, directory, extra_environment):
    directory.mkdir()
    subprocess.run([sys.executable, "-c", BUILDS, str(rigs_path), str(directory)],
                   env=child_environment() | extra_environment, capture_output=True, text=True, timeout=300,
                   check=True)
    return [load(directory / f"{index}.npz") for index in range(len(creatures()))]


def load(path):
    """Every array of a spec, as bytes with their dtype and shape, and its header (masses, joints, servos)."""
    with np.load(path) as arrays:
        found = {key: (arrays[key].dtype.str, arrays[key].shape, arrays[key].tobytes()) for key in arrays.files
                 if key != "header"}
        return found, json.loads(str(arrays["header"]))


def test_the_odd_rig_is_what_it_says():
    rig, settings = creatures()[1]
    spec = build_creature(rig, settings)
    assert spec.source["forward_from"] == "torso long axis"
    assert spec.body("wing_left").mass_model == spec.body("wing_right").mass_model == "shell"
    assert spec.body("body").mass_model == "solid" and spec.scene_scale != 1.0


@pytest.fixture(scope="module")
def rigs(tmp_path_factory):
    """The creatures' rigs, pickled: made here once, so every child builds from the same bits."""
    path = tmp_path_factory.mktemp("rigs") / "rigs.pickle"
    path.write_bytes(pickle.dumps(creatures()))
    return path


@pytest.fixture(scope="module")
def as_usual(rigs, tmp_path_factory):
    return build_in_a_child(rigs, tmp_path_factory.mktemp("builds") / "native", PATHS["native"])


@pytest.mark.parametrize("path", [name for name in PATHS if name != "native"])
def test_a_creature_is_built_the_same_bits_down_every_code_path_of_this_machine(rigs, as_usual, tmp_path, path):
    other = build_in_a_child(rigs, tmp_path / "other", PATHS[path])
    for (rig, _), (arrays, header), (wanted_arrays, wanted_header) in zip(creatures(), other, as_usual):
        assert arrays.keys() == wanted_arrays.keys()
        differ = [key for key in arrays if arrays[key] != wanted_arrays[key]]
        assert not differ, f"{rig.name} down {path}: {differ}"
        assert header == wanted_header  # masses, joints' stiffnesses, servos' gains: JSON keeps every bit


def test_the_eigen_decomposition_is_lapacks_up_to_rounding():
    rng = np.random.default_rng(3)
    for matrix in [rng.normal(size=(3, 3)) for _ in range(200)] + [np.diag([2.0, 1.0, 3.0]), np.eye(3)]:
        matrix = matrix + matrix.T
        values, vectors = portable_linalg.symmetric_eigen(matrix)
        scale = np.abs(matrix).max()
        np.testing.assert_allclose(values, np.linalg.eigh(matrix)[0], rtol=0, atol=4e-15 * scale)
        np.testing.assert_allclose(matrix @ vectors, vectors * values, rtol=0, atol=4e-15 * scale)
        np.testing.assert_allclose(vectors.T @ vectors, np.eye(3), rtol=0, atol=4e-15)


def test_the_products_are_numpys_up_to_rounding():
    rng = np.random.default_rng(4)
    rows, matrix, weights = rng.normal(size=(1000, 3)), rng.normal(size=(3, 3)), rng.uniform(size=1000)
    np.testing.assert_allclose(portable_linalg.matmul(rows, matrix), rows @ matrix, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(portable_linalg.matmul(matrix, rows[0]), matrix @ rows[0], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(portable_linalg.norm(rows), np.linalg.norm(rows, axis=1), rtol=1e-15)
    np.testing.assert_allclose(portable_linalg.weighted_sum(weights, rows), weights @ rows, rtol=1e-12)
    np.testing.assert_allclose(portable_linalg.sum_of_outer_products(rows * weights[:, None], rows),
                               (rows * weights[:, None]).T @ rows, rtol=1e-12)
    assert portable_linalg.quadratic_form(matrix, rows[0]) == pytest.approx(rows[0] @ matrix @ rows[0], rel=1e-12)
