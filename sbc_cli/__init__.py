"""sbc: reproducible research on uncertainty-aware human-robot shared control.

The package follows the data flow: `model` (pure math of the arbitration
model), `scene` (the PyBullet MICO scene), `sim` (trial loop and sweep),
`logs` (MCAP log format, reading and writing), `metrics` (success, time,
helpfulness, friendliness), `stats` (Mann-Whitney comparisons), `report`
(figures and HTML), `check` (the paper's findings) and `cli` (thin click layer).
"""

from __future__ import annotations

__all__ = ["__version__"]


def __getattr__(name: str) -> str:
    # The version is looked up on first use: importlib.metadata costs tens of
    # milliseconds, which `sbc --help` should not pay.
    if name != "__version__":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        found = version("sbc")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        found = "0.0.0+unknown"
    globals()["__version__"] = found
    return found
