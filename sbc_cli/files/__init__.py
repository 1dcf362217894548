"""Files of every command: one home for finding, verifying and writing them.

- `formats`: the one map from file extension to format (and the MCAP magic).
- `atomic`: the one atomic writer, temporary files, and the output checks
  (exists without --force, names an input, cannot be written).
- `manifest`: a run folder's `manifest.json`: reading, writing, SHA-256
  verification of every log (missing, changed, unplanned).
- `lifecycle`: output folders: what an existing one means (refused, `--force`,
  `--resume`), which files in it are sbc's own, its manifest.
- `discover`: what the inputs are (run folders, folders, logs and bags,
  tables, a manifest) and which log files they hold.
- `tables`: per-approach tables as files: reading, writing, the `success`
  column as booleans, whether a folder's table is current, the same trial
  given twice.
- `questionnaire`: the questionnaire CSV, read and written.

This is the lowest layer above `config` and `errors`: it imports nothing
else of sbc, computes no measure, and never imports click, the simulator or
the report. Gathering inputs into the per-approach table is
`sbc_cli.metrics.gather`, above the metrics.
"""

from __future__ import annotations

__all__ = ["atomic", "discover", "formats", "lifecycle", "manifest", "questionnaire", "tables"]
