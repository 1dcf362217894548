"""The metrics rows of a sweep's finished logs, spooled to disk as they arrive.

With `simulate(metrics=True)` every worker returns each log's per-approach
rows (`TrialRecord.metrics`, dicts of `session_metrics`). The parent keeps
none of them as Python objects: `RowSpool.add` appends a log's rows,
pickled and compressed, to an anonymous temporary file (gone when the spool
is closed or the process ends, also after `kill -9`) and keeps only its
place in two integer arrays and the log's path. `RowSpool.rows` reads one
log's rows back, `RowSpool.places` says where each log's rows are. A
1,000-set sweep (108,000 logs, 648,000 approaches) keeps about 10 MB here
(the paths) and some 100 MB in the temporary file. This module owns the
spool; it computes nothing and writes no table.
"""

from __future__ import annotations

import pickle
import tempfile
import zlib
from array import array
from typing import Any

__all__ = ["RowSpool"]

Rows = tuple[dict[str, Any], ...]


class RowSpool:
    """The rows of each log that reported them, in a temporary file, by log path."""

    def __init__(self) -> None:
        self._file = tempfile.TemporaryFile(prefix="sbc-rows-")  # noqa: SIM115 - see close
        self._end = 0
        self._paths: list[str] = []
        self._start = array("q")
        self._size = array("q")

    def __len__(self) -> int:
        return len(self._paths)

    def add(self, path: str, rows: Rows) -> None:
        """Keep one log's rows (appended; a log added twice keeps its last rows)."""
        blob = zlib.compress(pickle.dumps(tuple(rows), protocol=pickle.HIGHEST_PROTOCOL), 1)
        self._file.seek(self._end)
        self._file.write(blob)
        self._paths.append(path)
        self._start.append(self._end)
        self._size.append(len(blob))
        self._end += len(blob)

    def places(self) -> dict[str, int]:
        """Log path -> its entry (the last one when a log was added twice)."""
        return {p: k for k, p in enumerate(self._paths)}

    def rows(self, entry: int) -> Rows:
        """The rows of entry `entry` (see `places`)."""
        self._file.seek(self._start[entry])
        data = self._file.read(self._size[entry])
        return pickle.loads(zlib.decompress(data))  # type: ignore[no-any-return]

    def close(self) -> None:
        """Drop the temporary file (idempotent)."""
        self._file.close()
