"""Fixtures shared by several test modules."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def make_samples() -> ModuleType:
    """`sample_logs/make_samples.py`, the generator of the committed samples, as a module."""
    spec = importlib.util.spec_from_file_location("make_samples",
                                                  ROOT / "sample_logs" / "make_samples.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
