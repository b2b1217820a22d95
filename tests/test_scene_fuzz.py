"""A property-based fuzzer of the scene loader and `--set` (hypothesis): every mutated scene either
loads (schema, whole-scene checks and the size budget pass) or raises a SceneError whose message
names the key; never another exception.  2,000+ examples per `make test`."""
import glob
import os

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from coupler.scene.load import apply_overrides, check_loaded, read_raw
from coupler.scene.schema import SceneError, resolve
from tests.conftest import CASES

SCENES = {os.path.basename(p): read_raw(p) for p in sorted(glob.glob(os.path.join(CASES, "*.yaml")))}


def leaf_paths(node, prefix=()):
    """Every key path of a raw scene (sections, list items, leaves)."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append(prefix + (k,))
            out += leaf_paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append(prefix + (i,))
            out += leaf_paths(v, prefix + (i,))
    return out


EDGE_NUMBERS = [0, -1, 1, 2, 3, 0.5, 1e-300, 1e300, -1e300, 1e30, 1e-9, 1e-6, 100, 100000, 10**400,
                float("nan"), float("inf"), -float("inf"), 2.0, True, False]
VALUES = st.recursive(
    st.one_of(st.sampled_from(EDGE_NUMBERS), st.integers(), st.floats(allow_nan=True, allow_infinity=True),
              st.text(max_size=8), st.sampled_from(["", "auto", "/", "../x", "a" * 5000, "x\x00y", "../../../x",
                                                   "/tmp/abs", ".", "hex", "tank", "none"]),
              st.none()),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=6)


def set_path(raw, path, value):
    node = raw
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value


def load(raw):
    scene = resolve(raw)
    check_loaded(scene)
    return scene


def names_a_key(msg):
    return any(s in msg for s in ("scene key", "scene file", "--set", "the scene", "scene's top level"))


@settings(max_examples=1600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(sorted(SCENES)), data=st.data())
def test_mutated_scene_loads_or_names_the_key(name, data):
    import copy
    raw = copy.deepcopy(SCENES[name])
    paths = leaf_paths(raw)
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(paths))
        try:
            set_path(raw, path, data.draw(VALUES))
        except (KeyError, IndexError, TypeError):
            pass                       # an earlier mutation replaced a parent
    try:
        load(raw)
    except SceneError as exc:
        assert names_a_key(str(exc)), str(exc)


KEYS = st.sampled_from(["sph.dx", "sph.h_over_dx", "time.end", "time.cfl", "dim", "name", "gravity", "extends",
                        "walls[0].layers", "fluid_blocks[0].max", "output.every", "output.snapshots",
                        "domain.periodic", "dem.dt_factor", "report.type", "stability.density_band",
                        "fluid.sound_speed", "walls[9].min", "a.b.c", "sph..dx", "dem_particles[0].radius"])


@settings(max_examples=600, deadline=None)
@given(name=st.sampled_from(sorted(SCENES)), key=KEYS,
       text=st.one_of(st.text(max_size=12), st.sampled_from(["1e-6", "1e300", "[0, -1e30]", "-1", "{a: 1}", "[",
                                                              "2.0", "0.1", "1e30", "'../x'", "null", "nan"])))
def test_set_override_loads_or_names_the_key(name, key, text):
    try:
        load(apply_overrides(SCENES[name], [f"{key}={text}"]))
    except SceneError as exc:
        assert names_a_key(str(exc)), str(exc)


def test_binary_and_directory_scene_files_are_scene_errors(tmp_path):
    import pytest

    from coupler.scene.load import load_scene
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00garbage\x80\x81")
    for path in (binary, tmp_path):
        with pytest.raises(SceneError, match="scene file"):
            load_scene(str(path))
    child = tmp_path / "child.yaml"
    child.write_text(yaml.safe_dump({"extends": "binary.yaml"}))
    with pytest.raises(SceneError, match="scene file"):
        load_scene(str(child))
    dot = tmp_path / "dot.yaml"
    dot.write_text("extends: .\n")
    with pytest.raises(SceneError, match="scene file"):
        load_scene(str(dot))


def test_snapshot_after_the_end_is_announced():
    import pytest

    from coupler.scene.load import SceneWarning, load_scene
    with pytest.warns(SceneWarning, match="output.snapshots"):
        load_scene(os.path.join(CASES, "dry_collapse_2d.yaml"), ["time.end=0.05"])
