"""Naming the steps of a long analysis to a caller's ``stage`` callback, for a progress display.

Every long function of the core (:func:`icr.analyse` and what it calls) takes ``stage=None``:
a callable given each step's name as it starts (the command line shows it on the terminal).
"""

from __future__ import annotations


def report(stage, name: str) -> None:
    """``stage(name)``, if a ``stage`` callback was given."""
    if stage is not None:
        stage(name)


def within(stage, step: str):
    """The callback of a step's own steps: each name passed on to ``stage`` after ``step: ``
    (None without ``stage``)."""
    if stage is None:
        return None
    return lambda name: stage(f"{step}: {name}")
