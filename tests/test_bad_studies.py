"""Malformed and random study files get one clear StudyError, never a traceback from inside.

Hypothesis mutates a valid study (the Martin & Moyce file): it deletes keys, replaces values by
values of other types (numbers, strings, lists, mappings, None, negative or zero numbers), renames
keys and plugin names, at any depth, and also feeds wholly random YAML-like data. Whatever it
builds, parsing either succeeds or raises StudyError naming the file; every error line has a key
path and a message.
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
                    st.text(max_size=8), st.sampled_from(["mps", "sph", "cubic_spline", "0.01", "-1", "inf"]))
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
def mutated(draw):
    data = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 4))):
        path = draw(st.sampled_from(PATHS))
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
