"""Malformed and random study files get one clear StudyError, never a traceback from inside.

Hypothesis mutates a valid study (the Martin & Moyce file): it deletes keys, replaces values by
values of other types (numbers, strings, lists, mappings, None, negative or zero numbers), renames
keys and plugin names, at any depth, and also feeds wholly random YAML-like data. It also adds
sweeps (valid, misspelt, unknown, garbage paths; values of every type; product, zip, lists of
different lengths) and mutates a study of the second version (named scenes and fluids, runs).
Whatever it builds, parsing either succeeds or raises StudyError naming the file; every error
line has a key path and a message.
"""
from __future__ import annotations

import copy

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import STUDIES
from mpsph.errors import StudyError
from mpsph.study import parse_study

BASE = yaml.safe_load((STUDIES / "martin_moyce_1952.yaml").read_text())

scalars = st.one_of(st.none(), st.booleans(), st.integers(-5, 5), st.floats(-1e3, 1e3), st.sampled_from([float("nan"), float("inf")]),
                    st.text(max_size=8), st.sampled_from(["mps", "sph", "cubic_spline", "hydrostatic", "couette", "0.01", "-1",
                                                           "inf"]))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                       st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                      max_leaves=6)


def _paths(data, prefix=()):
    """Every key path of nested mappings and lists."""
    yield prefix
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _paths(v, prefix + (i,))


PATHS = [p for p in _paths(BASE) if p]


@st.composite
def mutated(draw, base=BASE, paths=PATHS):
    data = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 4))):
        path = draw(st.sampled_from(paths))
        parent = data
        try:
            for k in path[:-1]:
                parent = parent[k]
            last = path[-1]
            action = draw(st.sampled_from(["delete", "replace", "rename"]))
            if action == "delete" and isinstance(parent, dict):
                parent.pop(last, None)
            elif action == "rename" and isinstance(parent, dict) and last in parent:
                parent[draw(st.text(min_size=1, max_size=8))] = parent.pop(last)
            else:
                parent[last] = draw(values)
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed that path
    return data


def _check(data):
    try:
        parse_study(data, file="bad.yaml", base_dir=STUDIES, registry=REGISTRY[0])
    except StudyError as exc:
        text = str(exc)
        assert text.startswith("bad.yaml"), text
        assert exc.problems and all(isinstance(msg, str) and msg for _, msg in exc.problems), exc.problems


REGISTRY = []


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_studies_give_only_study_errors(registry, data):
    REGISTRY[:] = [registry]
    _check(data)


@settings(max_examples=50, deadline=None)
@given(values)
def test_random_data_gives_only_study_errors(registry, data):
    REGISTRY[:] = [registry]
    _check(data)


def test_an_output_folder_outside_the_study_is_refused(registry, tmp_path):
    import pytest

    data = copy.deepcopy(BASE)
    for bad in ("../elsewhere", "/tmp/out", "results/../../x"):
        data["output"] = bad
        with pytest.raises(StudyError, match=r"bad\.yaml: output: must be a folder inside the study's own"):
            parse_study(data, file="bad.yaml", base_dir=tmp_path, registry=registry)
    data["output"] = "results/mine"
    assert parse_study(data, file="bad.yaml", base_dir=tmp_path, registry=registry).output == tmp_path / "results/mine"


# --- sweeps and the second version of the schema ------------------------------------------------

SWEEP_PATHS = ["fluid.rheology.viscosity", "fluid.density", "time.dt", "time.end", "time.policy", "time.cfl",
               "scene.column_width", "scene.name", "methods.classic_mps.pressure.relaxation",
               "methods.classic_mps.radii.pressure", "methods.classic_mps.free_surface.beta",
               "methods.classic_mps.kernel", "methods.classic_mps.viscous_step", "figures.fields"]
BAD_PATHS = ["resolutions", "metrics", "name", "time", "tim.dt", "fluid.rheology.viscosty", "fluids.a.density",
             "scenes.x.width", "methods.nope.pressure.relaxation", "methods.classic_mps", "fluid..density",
             "fluid.density.value", "methods.classic_mps.free_surface.beta.x", "reference_run.spacing"]
sweep_paths = st.one_of(st.sampled_from(SWEEP_PATHS), st.sampled_from(BAD_PATHS), st.text(max_size=12),
                        st.sampled_from(SWEEP_PATHS).map(lambda p: p[:-1]))
sweep_values = st.lists(st.one_of(values, st.floats(1e-6, 1.0), st.sampled_from(["fixed", "adaptive", "mps"])),
                        max_size=3)
sweeps = st.one_of(st.fixed_dictionaries({}, optional={"product": st.dictionaries(sweep_paths, sweep_values, max_size=3),
                                                       "zip": st.dictionaries(sweep_paths, sweep_values, max_size=2)}),
                   values)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sweeps)
def test_random_sweeps_give_only_study_errors(registry, sweep):
    REGISTRY[:] = [registry]
    _check(dict(copy.deepcopy(BASE), sweep=sweep))


def _v2(base):
    data = copy.deepcopy(base)
    tall = dict(data["scene"], column_height=2 * data["scene"]["column_height"])
    data["scenes"] = {"square": data.pop("scene"), "tall": tall}
    data["fluids"] = {"water": data.pop("fluid"),
                      "oil": {"density": 900.0, "rheology": {"name": "newtonian", "viscosity": 0.05}}}
    data["runs"] = [{"scene": "square", "methods": list(data["methods"])},
                    {"scene": "tall", "fluid": "oil", "time": {"end": 0.1, "snapshots": [0.1]}, "resolutions": [0.005]}]
    data["sweep"] = {"product": {"fluids.oil.rheology.viscosity": [0.05, 0.1]}, "zip": {"time.dt": [1e-4, 5e-5]}}
    return data


V2 = _v2(BASE)
V2_PATHS = [p for p in _paths(V2) if p]


def test_the_second_version_base_is_valid(registry):
    study = parse_study(V2, file="v2.yaml", base_dir=STUDIES, registry=registry)
    # square with water x 2 dt and with oil x 2 viscosities x 2 dt; tall with oil x 2 x 2
    assert len(study.variants) == 2 + 4 + 4


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated(V2, V2_PATHS))
def test_mutated_second_version_studies_give_only_study_errors(registry, data):
    REGISTRY[:] = [registry]
    _check(data)
