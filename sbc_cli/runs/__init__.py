"""Inputs and outputs of every command: one home for reading and writing runs.

- `formats`: the one map from file extension to format.
- `atomic`: the one atomic writer, temporary files, and the output checks
  (exists without --force, names an input, cannot be written).
- `manifest`: a run folder's `manifest.json`: reading, writing, SHA-256
  verification of every log (missing, changed, unplanned).
- `discover`: what the inputs are (run folders, folders, sbc logs, foreign
  MCAP, tables, a manifest) and which log files they hold.
- `tables`: per-approach tables: reading, the `success` column as booleans,
  whether a folder's table is current, the same trial given twice.
- `gather`: the per-approach table of any inputs, as report, check and
  compare read them.

The submodules are imported on use (this file imports none of them), so
`sbc_cli.metrics` can use `discover` while `gather` uses `sbc_cli.metrics`.
This package owns finding, verifying and writing files; it computes no
measure and must not import click, the simulator or the report.
"""
