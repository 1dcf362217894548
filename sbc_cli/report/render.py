"""`render_report`: one self-contained HTML report of a run (docs/report.md).

A pipeline of four steps, one module each: gather the inputs
(`sbc_cli.metrics.gather`: a run folder's verified logs or its current metrics
table, tables and logs named directly), compute what the report shows
(`sbc_cli.report.data`: comparisons, provenance, the model figures' own
runs, the experiment part), draw the figures and build the sections
(`sbc_cli.report.sections`, drawing through `sbc_cli.report.figures` and
`sbc_cli.report.experiment_figures`), and render the jinja2 templates of
the package `sbc_cli.templates` (the top-level `templates/` folder, shipped
in the wheel) with autoescape on, so text from the inputs (file names,
policy names, participant ids) is always escaped. The output has no
network reference at all: CSS is inlined, images are `data:` URIs, and a
Content-Security-Policy forbids loading anything else. It is written
atomically and never over an existing file without `force`.

Extension point: `render_report(..., sections=[ReportSection(...)])` adds
sections (`sbc check` adds its findings this way, with verdict counts shown
at the top of the report) after the results and before the configuration;
they go through the same escaping templates. This module owns the
pipeline and the HTML; it must not compute statistics or draw.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import jinja2
import pandas as pd

from sbc_cli import __version__
from sbc_cli.config import Config
from sbc_cli.errors import Status
from sbc_cli.files.atomic import check_outputs, refuse_inputs, write_text
from sbc_cli.files.formats import input_kind, output_format
from sbc_cli.files.questionnaire import is_questionnaire
from sbc_cli.metrics.gather import Gathered, gather
from sbc_cli.recordings.mapping import Mapping
from sbc_cli.report.content import ReportError, ReportFigure, ReportSection, ReportTable
from sbc_cli.report.data import ReportData, compute_report, condition_label, policy_label
from sbc_cli.report.sections import build_sections
from sbc_cli.stats.compare import CompareResult
from sbc_cli.stats.comparisons import describe
from sbc_cli.stats.experiment import ExperimentData

__all__ = [
    "ReportError",
    "ReportFigure",
    "ReportTable",
    "ReportSection",
    "ReportResult",
    "render_report",
    "config_toml",
]


@dataclass
class ReportResult:
    """What `render_report` did.

    Attributes:
        out: the HTML file written.
        title: the report's title.
        sections: every section, in report order (figures inside).
        missing: the "what is missing" items.
        skipped: (input, reason) for every input that could not be used.
        warnings: notes on inputs that were ignored or data that does not fit.
        n_approaches: rows of the per-approach table the report shows.
        conditions: condition labels with data (e.g. "i0_a2").
        policies: policies with data, paper order first.
        seed, sets, config_digest: the data's provenance as the captions state it.
        compare: the `CompareResult` used, or None when there was nothing to compare.
        missing_logs: logs a manifest planned that are not on disk.
        incomplete: (run folder, reason) for each run whose manifest plans unwritten logs.
        experiment: the experiment part's data, or None without experiment data.
        dropped: questionnaire rows dropped for a bad value (data lost).
        described: one line on the data, simulated and experiment
            (`sbc_cli.stats.comparisons.describe`).
        file_warnings: (log, warning) of every log read with a warning (a mapping rule
            that matched nothing, an approach without an end, implausible units).
    """

    out: Path
    title: str
    sections: list[ReportSection]
    missing: list[str]
    skipped: list[tuple[Path, str]]
    warnings: list[str]
    n_approaches: int
    conditions: list[str]
    policies: list[str]
    seed: str
    sets: str
    config_digest: str
    compare: Any = None
    missing_logs: list[str] = field(default_factory=list)
    incomplete: list[tuple[Path, str]] = field(default_factory=list)
    experiment: ExperimentData | None = None
    dropped: list[tuple[Path, str]] = field(default_factory=list)
    described: str = ""
    file_warnings: list[tuple[Path, str]] = field(default_factory=list)

    @property
    def figures(self) -> list[ReportFigure]:
        """Every figure of the report, in order."""
        return [f for s in self.sections for f in s.figures]

    @property
    def partial(self) -> bool:
        """True when inputs were skipped, planned logs are missing or questionnaire rows
        were dropped (the CLI's exit 3)."""
        return bool(self.skipped or self.missing_logs or self.dropped)

    @property
    def status(self) -> Status:
        """The inputs skipped and questionnaire rows dropped, the runs incomplete, the notes."""
        return Status([*self.skipped, *self.dropped], list(self.incomplete), [],
                      [*self.warnings, *(f"{p}: {w}" for p, w in self.file_warnings)])


# --------------------------------------------------------------------------- helpers


def config_toml(config: Config) -> str:
    """The config as TOML that `load_config` reads back to the same config."""
    lines: list[str] = []

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        raise TypeError(f"cannot write {type(v).__name__} as TOML")

    for section, values in config.to_dict().items():
        if lines:
            lines.append("")
        lines.append(f"[{section}]")
        for key, v in values.items():
            lines.append(f"{key} = {value(v)}")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- render


def _environment() -> jinja2.Environment:
    root = resources.files("sbc_cli.templates")

    def load(name: str) -> str | None:
        res = root.joinpath(name)
        return res.read_text(encoding="utf-8") if res.is_file() else None

    return jinja2.Environment(loader=jinja2.FunctionLoader(load), autoescape=True,
                              undefined=jinja2.StrictUndefined, trim_blocks=True,
                              lstrip_blocks=True, keep_trailing_newline=True)


def render_report(inputs: list[Path], out: Path, config: Config | None = None,
                  force: bool = False, title: str | None = None, *,
                  sections: Sequence[ReportSection] = (), table: pd.DataFrame | None = None,
                  compare: CompareResult | None = None,
                  mapping: Mapping | None = None) -> ReportResult:
    """Render the HTML report of runs, logs, metrics tables and experiment sessions.

    A pipeline: gather the inputs (`sbc_cli.metrics.gather`), compute what is shown
    (`sbc_cli.report.data.compute_report`), draw the figures and build the
    sections (`sbc_cli.report.sections.build_sections`), render the template.

    Args:
        inputs: run folders (manifest.json, logs and/or a metrics table), MCAP logs,
            metrics tables (.csv, .parquet, .json), experiment folders (logs, a session
            table, questionnaire.csv) and questionnaire CSV files.
        out: the HTML file to write (atomically).
        config: the config for the model figures and for computing metrics from
            logs; default the first manifest's, else the documented defaults.
        force: overwrite an existing `out`.
        title: the report title; default names the inputs.
        sections: extra sections (the extension point, e.g. `sbc check` findings),
            placed after the results and before the configuration.
        table: the rows of the per-approach table file among the inputs, read already
            (any columns the report reads, any dtypes: `sbc reproduce` gives the compact
            columns of `sbc_cli.files.tables.read_columns`); the file is then not read.
        compare: the simulation comparison of exactly those rows (`comparisons`), to use
            instead of computing it again.
        mapping: how to read logs that are not sbc logs (ROS bags, foreign MCAP) where no
            session table names a mapping, as `sbc metrics --mapping`.

    Returns:
        A ReportResult; `skipped` lists the inputs that could not be used.

    Raises:
        OutputExistsError: `out` exists and not force, or it is one of the inputs.
        OutputError: `out` cannot be written.
        ReportError: no input gave any data.
        NoInputError: no input exists.
        ConfigError: a bad config, or an --out extension that is not .html.
    """
    out = Path(out)
    output_format(out, ("html",), default="html")
    check_outputs([out], force, inputs)
    if not inputs:
        raise ReportError("no inputs given")
    paths = [Path(p) for p in inputs]
    run = _gathered(paths, config, table, mapping)
    refuse_inputs([out], run.files)
    config, config_source = run.config, run.config_source
    data = compute_report(run, config, config_source, paths, compare)
    if run.table.empty and data.experiment is None:
        reasons = "; ".join(f"{p}: {r}" for p, r in run.skipped[:5]) or "nothing found"
        raise ReportError(f"no approach could be read from the inputs ({reasons})")
    all_sections, missing = build_sections(data, sections, config_toml(config))
    report_title = title or ("sbc report: " + ", ".join(str(p) for p in inputs))
    html = _environment().get_template("report.html").render(
        title=report_title, version=__version__, sections=all_sections,
        facts=_facts(data), badges=[s for s in all_sections if s.counts],
        partial=bool(missing))
    write_text(out, html)
    ed = data.experiment
    return ReportResult(out=out, title=report_title, sections=all_sections, missing=missing,
                        skipped=list(run.skipped) + (ed.skipped if ed else []),
                        warnings=data.warnings, n_approaches=len(data.table),
                        conditions=[condition_label(i, a) for i, a in data.conds],
                        policies=data.policies, seed=data.seed_text, sets=data.sets_text,
                        config_digest=data.digest, compare=data.cmp,
                        missing_logs=list(run.missing_logs),
                        incomplete=list(run.incomplete), experiment=ed,
                        dropped=ed.dropped if ed else [],
                        described=describe(data.placed, ed, len(data.table) - len(data.placed)
                                           - (len(ed.rows) if ed else 0)),
                        file_warnings=list(run.file_warnings))


def _gathered(paths: list[Path], config: Config | None, table: pd.DataFrame | None,
              mapping: Mapping | None = None) -> Gathered:
    """The inputs gathered (`gather`); with `table`, the table file among them is not read
    again but stands for it as `gather` would have recorded it."""
    readable = [p for p in paths if not is_questionnaire(p)] or paths
    if table is None:
        return gather(readable, config, mapping)
    tables = [p for p in readable if input_kind(p) == "table"]
    if len(tables) != 1:
        raise ReportError("render_report(table=...) needs exactly one table among the inputs")
    run = gather([p for p in readable if p not in tables], config, mapping)
    run.table = table
    run.files.extend(tables)
    run.used.append((str(tables[0]), "metrics table", len(table)))
    return run


def _facts(d: ReportData) -> list[tuple[str, str]]:
    """The header's facts: what data the report holds and where it came from."""
    ed = d.experiment
    facts = [("approaches", str(len(d.table)))]
    if len(d.placed) or ed is None:
        facts += [("policies", ", ".join(policy_label(p) for p in d.policies) or "none"),
                  ("conditions with data", f"{len(d.conds)} of {d.n_i * d.n_a}"),
                  ("sets per condition", d.sets_text), ("seed", d.seed_text)]
    if ed is not None:
        facts += [("experiment trials", str(len(ed.trials))),
                  ("participants", str(len(ed.participants))),
                  ("questionnaires", str(len(ed.scores))),
                  ("experiment conditions", ", ".join(ed.conditions) or "none")]
    return facts + [("config digest", d.digest),
                    ("data config digest", ", ".join(d.data_digests) or "unknown")]
