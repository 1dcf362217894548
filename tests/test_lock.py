"""The set-up is locked: what this venv holds is what uv.lock says (docs/lock.md)."""

from __future__ import annotations

import re
import sys
from importlib.metadata import distributions
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _locked() -> dict[str, set[str]]:
    lock = tomllib.loads((ROOT / "uv.lock").read_text(encoding="utf-8"))
    out: dict[str, set[str]] = {}
    for pkg in lock["package"]:
        out.setdefault(_norm(pkg["name"]), set()).add(pkg.get("version", ""))
    return out


def test_every_installed_distribution_is_at_the_locks_version():
    if not (ROOT / ".venv").exists() or Path(sys.prefix).resolve() != (ROOT / ".venv").resolve():
        pytest.skip("not the project's .venv (made by .ci/install from uv.lock)")
    locked = _locked()
    wrong = []
    for dist in distributions():
        name = _norm(dist.metadata["Name"])
        if name == "sbc":
            continue
        if name not in locked:
            wrong.append(f"{name} {dist.version} (not in uv.lock)")
        elif dist.version not in locked[name]:
            wrong.append(f"{name} {dist.version} (uv.lock: {', '.join(sorted(locked[name]))})")
    assert not wrong, wrong


def test_linter_and_type_checker_are_pinned_exactly():
    """pyproject's dev extra pins ruff and mypy with ==, at the lock's versions."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    dev = project["project"]["optional-dependencies"]["dev"]
    locked = _locked()
    for tool in ("ruff", "mypy"):
        pins = [d for d in dev if re.match(rf"{tool}\s*==", d)]
        assert len(pins) == 1, dev
        assert pins[0].split("==")[1].strip() in locked[tool]


def test_uv_itself_is_pinned_with_hashes():
    text = (ROOT / ".ci" / "uv-requirements.txt").read_text(encoding="utf-8")
    assert re.search(r"^uv==\d+\.\d+\.\d+ \\$", text, re.M)
    assert len(re.findall(r"--hash=sha256:[0-9a-f]{64}", text)) >= 1
