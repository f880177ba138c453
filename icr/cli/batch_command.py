"""``icr batch``: the main job over a dataset on Ray (a physics command: imports ``sim``)."""

from __future__ import annotations


def add_parser(sub):
    pass
