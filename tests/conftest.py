"""Shared helpers of the test suite."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

STUDIES = Path(__file__).resolve().parents[1] / "studies"


@pytest.fixture(scope="session")
def registry():
    from mpsph.registry import default_registry

    return default_registry()


def load(name: str, registry, **time_changes):
    """A study of studies/ with some of its time settings replaced."""
    from mpsph.study import load_study

    study = load_study(STUDIES / name, registry)
    if time_changes:
        study = dataclasses.replace(study, time=dataclasses.replace(study.time, **time_changes))
    return study


def with_resolutions(study, resolutions):
    return dataclasses.replace(study, resolutions=tuple(resolutions))
