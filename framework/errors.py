"""Errors a user sees: each names where the problem is and, for a bad name, the nearest valid one."""
from __future__ import annotations

import difflib
from collections.abc import Iterable


class MpsphError(Exception):
    """Base of the errors mpsph reports to users (the command line prints them without a traceback)."""


class PluginError(MpsphError):
    """A plugin failed to load, declares a bad hook, or a component name is unknown."""


class StudyError(MpsphError):
    """A study file is invalid: ``problems`` lists (key path, message) pairs, ``file`` names the file."""

    def __init__(self, file: str, problems: list[tuple[str, str]]) -> None:
        self.file, self.problems = file, problems
        lines = [f"{file}: {key}: {msg}" if key else f"{file}: {msg}" for key, msg in problems]
        super().__init__("\n".join(lines))


class SimulationError(MpsphError):
    """A run stopped: ``diagnosis`` says which step, which guard, which particles and which limit."""

    def __init__(self, diagnosis: dict) -> None:
        self.diagnosis = diagnosis
        super().__init__("; ".join(f"{k}: {v}" for k, v in diagnosis.items()))


def nearest(name: str, choices: Iterable[str]) -> str:
    """A hint naming the closest valid choice(s), e.g. "did you mean 'mps'? (valid: mps, isph)"."""
    choices = sorted(set(choices))
    if not choices:
        return "nothing is valid here"
    close = difflib.get_close_matches(str(name), choices, n=1, cutoff=0.5)
    valid = ", ".join(choices)
    return (f"did you mean '{close[0]}'? (valid: {valid})" if close else f"valid: {valid}")
