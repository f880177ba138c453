"""Shared fixtures: the bundled models, the shared real meshes (skipped when absent)."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

import icr

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
SHARED_MESHES = ROOT.parent / "shared" / "meshes"


def shared_mesh(relative: str) -> Path:
    """Path of a mesh in ../shared/meshes, or skip the test with the reason."""
    path = SHARED_MESHES / relative
    if not path.is_file():
        pytest.skip(f"optional data folder absent: {path} not found (../shared/meshes)")
    return path


def _surface(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return icr.load_surface(path)


@pytest.fixture(scope="session")
def box_surface():
    return _surface(MODELS / "box.obj")


@pytest.fixture(scope="session")
def knight_surface():
    return _surface(MODELS / "knight.obj")


@pytest.fixture(scope="session", params=["box", "knight"])
def model_surface(request):
    return _surface(MODELS / f"{request.param}.obj")
