"""Pin uv, ruff and mypy to their newest releases on PyPI (for .ci/refresh-lock).

uv is pinned in .ci/uv-requirements.txt with the sha256 of every file of the
release; ruff and mypy are pinned with ``==`` in pyproject.toml's dev extra.
Reads PyPI's simple JSON API (PEP 691), takes the newest final release.
"""

from __future__ import annotations

import json
import re
import sys
import urllib.request
from pathlib import Path

SIMPLE = "https://pypi.org/simple/{}/"
ROOT = Path(__file__).resolve().parent.parent


def _index(name: str) -> dict:
    req = urllib.request.Request(
        SIMPLE.format(name), headers={"Accept": "application/vnd.pypi.simple.v1+json"}
    )
    with urllib.request.urlopen(req, timeout=60) as resp:
        return json.load(resp)


def _newest(index: dict) -> str:
    finals = [v for v in index["versions"] if re.fullmatch(r"\d+(\.\d+)*", v)]
    return max(finals, key=lambda v: tuple(int(p) for p in v.split(".")))


def pin_uv(index: dict, version: str) -> None:
    hashes = [
        f["hashes"]["sha256"]
        for f in index["files"]
        if f["filename"].startswith(f"uv-{version}-") or f["filename"] == f"uv-{version}.tar.gz"
    ]
    path = ROOT / ".ci" / "uv-requirements.txt"
    head = [line for line in path.read_text().splitlines() if line.startswith("#")]
    body = [f"uv=={version} \\"] + [
        f"    --hash=sha256:{h}" + (" \\" if i < len(hashes) - 1 else "")
        for i, h in enumerate(hashes)
    ]
    path.write_text("\n".join(head + body) + "\n")


def pin_exact(name: str, version: str) -> None:
    path = ROOT / "pyproject.toml"
    text, n = re.subn(rf'"{name}==[^"]+"', f'"{name}=={version}"', path.read_text())
    if n != 1:
        sys.exit(f"pyproject.toml: expected one exact pin of {name}, found {n}")
    path.write_text(text)


def main(names: list[str]) -> None:
    for name in names:
        index = _index(name)
        version = _newest(index)
        if name == "uv":
            pin_uv(index, version)
        else:
            pin_exact(name, version)
        print(f"{name} -> {version}")


if __name__ == "__main__":
    main(sys.argv[1:])
