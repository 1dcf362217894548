"""sbc: reproducible research on uncertainty-aware human-robot shared control.

The package follows the data flow: `model` (pure math of the arbitration
model), `scene` (the PyBullet MICO scene), `sim` (trial loop and sweep),
`logs` (MCAP log format, reading and writing), `metrics` (success, time,
helpfulness, friendliness), `stats` (Mann-Whitney comparisons), `report`
(figures and HTML), `check` (the paper's findings) and `cli` (thin click layer).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("sbc")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
