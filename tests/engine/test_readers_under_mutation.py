"""The readers under seeded random mutation of valid files (a property test without
hypothesis: a private numpy Generator with a fixed seed): presets, champion files, stored-run
records, checkpoints and creature specs, each mutated a few hundred times (values swapped for
other types, extremes, deletions, unknown keys, truncated text, flipped bytes). Every mutation
is either read (and what is read is valid) or refused with a FlapError, never another exception."""

import copy
import io
import json
import math

import numpy as np
import pytest

from flap_addon import presets
from flap_addon.creature.spec import CreatureSpec
from flap_addon.errors import FlapError
from flap_addon.evolution.champion import Champion, example_path
from flap_addon.evolution.run import Checkpoint, EvolutionRun, builtin_creature
from flap_addon.run_record import RunRecord

MUTATIONS = 300  # per format
SMALL = presets.settings("quick").replace("evolution", population=4).replace("flight", duration=0.5)
STRANGE = (None, True, False, 0, -1, 1, 2, 3, 0.5, -0.0, 1e308, -1e308, 1e12, 10**12, 2**64, math.nan, math.inf,
           -math.inf, "", "no", "yes", "true", "0", "paper", "held", "substep", "flap-run", [], [1], [1, 2, 3],
           ["held", "held"], [None], {}, {"a": 1}, {"population": 2})


@pytest.fixture(scope="module")
def run_directory(tmp_path_factory):
    directory = tmp_path_factory.mktemp("run")
    EvolutionRun.start(directory, builtin_creature(SMALL), SMALL, seed=3, threads=1).step()
    return directory


def mutated_document(document, rng):
    """A deep copy of a JSON tree with one to three random nodes replaced, removed or added to."""
    document = copy.deepcopy(document)
    for _ in range(rng.integers(1, 4)):
        parent, key = _random_node(document, rng)
        if parent is None:
            return _strange(document, rng)
        action = rng.integers(4)
        if action == 0 and isinstance(parent, dict):
            del parent[key]
        elif action == 0:
            parent.pop(key)
        elif action == 1 and isinstance(parent, dict):
            parent[str(rng.choice(["wind", "populaton", "format", "x"]))] = _strange(None, rng)
        else:
            parent[key] = _strange(parent[key], rng)
    return document


def _random_node(document, rng):
    """(parent, key) of a node chosen by a random walk from the root, or (None, None) for the root."""
    parent, key, node = None, None, document
    while isinstance(node, (dict, list)) and node and rng.random() < 0.8:
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        parent, key = node, keys[rng.integers(len(keys))]
        node = node[key]
    return parent, key


def _strange(value, rng):
    """Something in place of `value`: a strange value, or `value` as text, scaled or cut short."""
    choice = rng.integers(5)
    if choice == 0 and isinstance(value, (int, float)) and not isinstance(value, bool):
        return value * float(rng.choice([-1, 10, 1e6, 1e300]))
    if choice == 1 and value is not None:
        return str(value)
    if choice == 2 and isinstance(value, (list, str)) and value:
        return value[:rng.integers(len(value))]
    return STRANGE[rng.integers(len(STRANGE))]


def mutated_text(text, rng):
    """JSON text cut short or with a character changed."""
    at = int(rng.integers(len(text)))
    if rng.random() < 0.5:
        return text[:at]
    return text[:at] + str(rng.choice(list('{}[]",:0-9eE.ntf '))) + text[at + 1:]


def mutated_bytes(data, rng):
    """A file cut short, or with one to eight bytes changed."""
    if rng.random() < 0.3:
        return data[:rng.integers(len(data))]
    data = bytearray(data)
    for at in rng.integers(0, len(data), rng.integers(1, 9)):
        data[at] = int(rng.integers(256))
    return bytes(data)


def read_or_refused(read):
    """Whether `read()` read (True) or refused with a FlapError (False); anything else fails the test."""
    try:
        read()
    except FlapError:
        return False
    return True


def _each(rng, valid, mutate, read):
    """Mutate valid files MUTATIONS times; every mutant read or refused. Both happen, or the test tests nothing."""
    outcomes = [read_or_refused(lambda: read(mutate(valid[rng.integers(len(valid))], rng)))
                for _ in range(MUTATIONS)]
    assert 0 < sum(outcomes) < len(outcomes), "some mutants read, some refused"


def _settings(document):
    settings = presets.RunSettings.from_dict(document)
    assert presets.RunSettings.from_dict(settings.to_dict()) == settings  # what is read is valid


def test_presets(tmp_path):
    rng = np.random.default_rng(19)
    documents = [presets.load(name) for name in presets.available()]
    _each(rng, documents, mutated_document, _settings)
    texts = [json.dumps(document) for document in documents]
    paths = (tmp_path / f"{n}.json" for n in range(10**6))

    def read_file(text):
        path = next(paths)
        path.write_text(text)
        presets.settings(str(path))
    _each(rng, texts, lambda text, rng: mutated_text(text, rng) if rng.random() < 0.5 else text, read_file)


def test_champion_files():
    rng = np.random.default_rng(20)
    documents = [json.loads(example_path().read_text())]
    _each(rng, documents, mutated_document, lambda document: Champion.from_document(document, "'x.json'"))


def test_stored_run_records(run_directory):
    rng = np.random.default_rng(21)
    texts = [RunRecord.pack(run_directory, 2).dumps(), RunRecord.example().dumps()]

    def mutate(text, rng):
        if rng.random() < 0.3:
            return mutated_text(text, rng)
        return json.dumps(mutated_document(json.loads(text), rng))

    def read(text):
        record = RunRecord.loads(text, where="Text 'Flap Run'")
        record.creature()
        if record.champion_document is not None:
            record.champion()
    _each(rng, texts, mutate, read)


def test_checkpoints(run_directory, tmp_path):
    rng = np.random.default_rng(22)
    valid = (run_directory / "checkpoint.npz").read_bytes()
    stored = dict(np.load(run_directory / "checkpoint.npz"))
    header = json.loads(str(stored["header"]))
    path = tmp_path / "checkpoint.npz"

    def mutate(data, rng):
        if rng.random() < 0.3:
            return mutated_bytes(data, rng)
        arrays = {**stored, "header": np.array(json.dumps(mutated_document(header, rng)))}
        if rng.random() < 0.3:
            name = str(rng.choice(["population", "fitness", "champion_genome"]))
            replacements = [arrays[name][:-1], np.zeros(arrays[name].shape, dtype=int), np.full(3, np.nan),
                            np.zeros((4, 418, 1)), np.array("x")]
            arrays[name] = replacements[rng.integers(len(replacements))]
        buffer = io.BytesIO()
        np.savez(buffer, **arrays)
        return buffer.getvalue()

    def read(data):
        path.write_bytes(data)
        Checkpoint.read(path)
    _each(rng, [valid], mutate, read)


def test_creature_specs(run_directory):
    rng = np.random.default_rng(23)
    valid = (run_directory / "creature.npz").read_bytes()
    stored = dict(np.load(run_directory / "creature.npz"))
    header = json.loads(str(stored["header"]))

    def mutate(data, rng):
        if rng.random() < 0.3:
            return mutated_bytes(data, rng)
        arrays = {**stored, "header": np.array(json.dumps(mutated_document(header, rng)))}
        buffer = io.BytesIO()
        np.savez(buffer, **arrays)
        return buffer.getvalue()
    _each(rng, [valid], mutate, lambda data: CreatureSpec.load(io.BytesIO(data)))
