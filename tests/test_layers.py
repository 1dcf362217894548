"""The package graph of sbc_cli is a DAG whose arrows all point down (STYLE item 14).

An ast walk of every import (module level and inside functions) of every
module, mapped to its package. Each package may import only packages below
it in LAYERS; `sbc_cli/__init__.py` (the version) is the bottom.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "sbc_cli"

LAYERS: tuple[str, ...] = (
    "sbc_cli",      # the version, nothing else
    "errors",
    "config",
    "model",        # the paper's math
    "files",        # atomic writes, formats, manifests, discovery, table files
    "scene",        # the MICO scene
    "logs",         # sbc's own log format: writing, reading, validating
    "recordings",   # other people's recordings: bags, mappings, sessions, plausibility
    "metrics",      # measures from logs; gathering inputs into tables
    "stats",        # tests, the experiment analysis
    "sim",          # the engine, the sweep
    "report",       # figures and the HTML report
    "check",        # the paper's findings
    "teleop",       # live and synthetic human input, the experiment protocol
    "pipelines",    # reproduce, sensitivity
    "evaluate",     # sbc evaluate
    "cli",          # the click layer
)


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "sbc_cli"


def _edges() -> dict[tuple[str, str], set[str]]:
    edges: dict[tuple[str, str], set[str]] = {}
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT.parent).with_suffix("")
        src = "sbc_cli" if rel.parts == ("sbc_cli", "__init__") else rel.parts[1]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names: list[str] = []
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
                if node.module == "sbc_cli":  # `from sbc_cli import config` or `__version__`
                    names = [f"sbc_cli.{a.name}" if a.name in LAYERS else "sbc_cli"
                             for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            for name in names:
                if name == "sbc_cli" or name.startswith("sbc_cli."):
                    dst = _package(name)
                    if dst != src:
                        edges.setdefault((src, dst), set()).add(str(rel))
    return edges


def test_every_package_is_in_a_layer():
    packages = {p.name for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    modules = {p.stem for p in ROOT.glob("*.py") if p.stem != "__init__"}
    assert packages | modules | {"sbc_cli"} == set(LAYERS) - {"templates"}


def test_imports_point_down():
    rank = {name: k for k, name in enumerate(LAYERS)}
    up = {(s, d): sorted(f) for (s, d), f in _edges().items() if rank[d] >= rank[s]}
    assert not up, f"imports that point up or sideways: {up}"


def test_the_graph_has_no_cycle():
    graph: dict[str, set[str]] = {}
    for s, d in _edges():
        graph.setdefault(s, set()).add(d)
    state: dict[str, int] = {}

    def visit(n: str, path: list[str]) -> None:
        if state.get(n) == 1:
            raise AssertionError("cycle: " + " -> ".join([*path, n]))
        if state.get(n) == 2:
            return
        state[n] = 1
        for m in sorted(graph.get(n, ())):
            visit(m, [*path, n])
        state[n] = 2

    for node in sorted(graph):
        visit(node, [])


def test_the_walk_sees_function_level_imports():
    """A lazy import inside a function is an arrow too (the CLI imports lazily)."""
    edges = _edges()
    assert ("cli", "pipelines") in edges and ("cli", "evaluate") in edges


def test_no_library_function_is_over_80_lines():
    """Issue 17's size rule, for the whole library (numba kernels included)."""
    long = []
    for path in sorted(ROOT.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = (node.end_lineno or node.lineno) - node.lineno + 1
                if n > 80:
                    where = path.relative_to(ROOT.parent)
                    long.append(f"{where}:{node.lineno} {node.name} ({n} lines)")
    assert not long, long
