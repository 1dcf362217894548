"""`sbc compare`: parse options, call `gather` and `compare`, print or write the result.

The command owns the option syntax, the three output formats (a text table,
CSV of one table, the JSON of docs/compare.md) and the exit code: 0 when
every input was used, 3 when some were skipped, 1 when no approach could be
read, 2 for usage errors (unknown column, bad thresholds, an existing --out
without --force). The statistics are `sbc_cli.stats.compare.compare`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import click
import pandas as pd

from sbc_cli.cli.common import (
    config_option,
    explicit,
    fail,
    force_option,
    handle_errors,
    one_line,
    warn,
    warn_incomplete,
    warn_skipped,
)
from sbc_cli.config import Config, load_config
from sbc_cli.errors import EXIT_FAILURE, EXIT_OK, EXIT_PARTIAL, ConfigError
from sbc_cli.files.atomic import check_outputs, refuse_inputs, write_text
from sbc_cli.files.formats import output_format
from sbc_cli.files.questionnaire import find_questionnaires, is_questionnaire
from sbc_cli.logs.mapping import load_mapping
from sbc_cli.metrics.gather import gather
from sbc_cli.model.policies import REFERENCE_POLICY
from sbc_cli.stats.compare import (
    CI_LEVEL,
    CI_METHOD,
    DEFAULT_GROUP_BY,
    DEFAULT_MEASURES,
    CompareResult,
    compare,
)
from sbc_cli.stats.experiment import SCORE_MEASURES, experiment_analysis, sort_by_condition

__all__ = ["compare_command", "parse_columns", "parse_thresholds", "text_output",
           "json_output"]


def parse_columns(values: tuple[str, ...] | str | None, default: tuple[str, ...]
                  ) -> tuple[str, ...]:
    """Comma-separated (and/or repeated) column names; None gives the default."""
    if values is None or values == ():
        return default
    parts = [values] if isinstance(values, str) else list(values)
    return tuple(c.strip() for part in parts for c in part.split(",") if c.strip())


def parse_thresholds(text: str, config: Config) -> tuple[float, float]:
    """'sim', 'exp' (the config's stats thresholds) or 'P1,P2'."""
    key = text.strip().lower()
    if key == "sim":
        return config.stats.sim_thresholds
    if key == "exp":
        return config.stats.exp_thresholds
    try:
        t0, t1 = (float(v) for v in key.split(","))
    except ValueError:
        raise ConfigError(f"--thresholds: cannot read {text!r} (use sim, exp or e.g. "
                          "0.01,0.05)") from None
    if not 0 < t0 <= t1 <= 1:
        raise ConfigError(f"--thresholds: need 0 < P1 <= P2 <= 1, got {text!r}")
    return (t0, t1)


def _cell(v: Any, spec: str) -> str:
    if v is None or v is pd.NA:
        return "-"
    if isinstance(v, float):
        return "-" if v != v else format(v, spec)
    return one_line(str(v)) if str(v) != "" else "''"


def _text_table(df: pd.DataFrame, specs: dict[str, str]) -> str:
    shown = pd.DataFrame({c: [_cell(v, specs.get(c, "")) for v in df[c]] for c in df.columns})
    return shown.to_string(index=False)


def text_output(result: CompareResult, success: bool = True) -> str:
    """The human tables printed on stdout (`success`: with the success-rate table)."""
    t0, t1 = result.thresholds
    corr = ", Holm-adjusted" if result.correction == "holm" else ""
    lines = [
        f"Mann-Whitney U (two-sided) of each policy against {result.reference!r}{corr}; "
        f"marker: dot p < {t0:g}, circle p < {t1:g}, else cross; none = no test",
        "r = 1 - 2U/(n_policy n_reference): r > 0 when the policy's values are smaller",
    ]
    tests = result.tests.drop(columns=["reference"])
    if result.correction is None:
        tests = tests.drop(columns=["p_adjusted"])
    specs = {"median_policy": ".4g", "median_reference": ".4g", "U": ".1f", "p": ".3g",
             "p_adjusted": ".3g", "effect_size": ".3f"}
    lines.append(_text_table(tests.rename(columns={"effect_size": "r"}),
                             {("r" if k == "effect_size" else k): v for k, v in specs.items()})
                 if len(tests) else "(no tests)")
    if not success:
        return "\n".join(lines) + "\n"
    lines.append("")
    lines.append(f"Success rate with {CI_METHOD.capitalize()} {100 * CI_LEVEL:g} % interval")
    lines.append(_text_table(result.success, {"rate": ".3f", "ci_low": ".3f",
                                              "ci_high": ".3f"})
                 if len(result.success) else "(no success column)")
    return "\n".join(lines) + "\n"


def json_output(result: CompareResult, inputs: list[Path], skipped: list[tuple[Path, str]],
                exit_code: int, questionnaires: CompareResult | None = None) -> str:
    """The JSON document: `CompareResult.to_json` plus the CLI's inputs and skipped files.

    With `--experiment` and questionnaires, `questionnaires` holds their comparison.
    """
    doc = result.to_json()
    if questionnaires is not None:
        doc["questionnaires"] = questionnaires.to_json()
    doc["inputs"] = [str(p) for p in inputs]
    doc["skipped_files"] = [{"file": str(p), "reason": r} for p, r in skipped]
    doc["exit_code"] = exit_code
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"


def _experiment(table: pd.DataFrame, config: Config, questionnaires: list[Path],
                group_by: tuple[str, ...], reference: str, levels: tuple[float, float],
                holm: bool) -> tuple[pd.DataFrame, list[tuple[Path, str]],
                                     CompareResult | None, list[str]]:
    """--experiment: the experiment rows, lost questionnaire data, the questionnaires'
    comparison and the condition order."""
    ed = experiment_analysis(table, config, questionnaires)
    for w in ed.warnings:
        warn(f"warning: {w}")
    scores = None
    if len(ed.scores):
        scores = sort_by_condition(compare(
            ed.scores, measures=SCORE_MEASURES, group_by=group_by, reference=reference,
            thresholds=levels, correction="holm" if holm else None), ed.conditions)
    return ed.rows, ed.skipped + ed.dropped, scores, ed.conditions


@click.command("compare")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--by", "by", default=",".join(DEFAULT_GROUP_BY), show_default=True,
              help="Comma-separated columns of the table to group by; '' for none.")
@click.option("--measure", "measures", multiple=True,
              help="Column to compare (repeatable or comma-separated). "
                   f"Default: {','.join(DEFAULT_MEASURES)}.")
@click.option("--reference", default=REFERENCE_POLICY, show_default=True,
              help="Policy every other policy is tested against.")
@click.option("--thresholds", default="sim", show_default=True,
              help="Marker thresholds: sim (0.001,0.01), exp (0.01,0.05) or P1,P2; "
                   "sim/exp come from [stats] of the config.")
@click.option("--holm", is_flag=True, help="Holm correction across all tests of the output.")
@click.option("--format", "fmt", type=click.Choice(["text", "csv", "json"]), default="text",
              show_default=True,
              help="Output format; with --out, the extension (.txt, .csv, .json) decides.")
@click.option("--table", "which", type=click.Choice(["tests", "success"]), default="tests",
              show_default=True, help="Which table --format csv writes.")
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the output to this file (atomically) instead of stdout.")
@click.option("--experiment", is_flag=True,
              help="Experiment sessions only (rows with an experiment condition), grouped by "
                   "condition at the experiment thresholds unless --by/--thresholds say "
                   "otherwise; questionnaires among the inputs are compared too.")
@click.option("--mapping", "mapping_path",
              type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="TOML mapping for MCAP inputs that are not sbc logs (docs/mapping.md).")
@config_option
@force_option
@handle_errors
def compare_command(inputs: tuple[Path, ...], by: str, measures: tuple[str, ...],
                    reference: str, thresholds: str, holm: bool, fmt: str, which: str,
                    out: Path | None, experiment: bool, mapping_path: Path | None,
                    config_path: Path | None, force: bool) -> None:
    """Mann-Whitney U of each policy against the bell-shaped one, and success rates.

    INPUTS are per-approach tables from `sbc metrics` (.csv, .parquet, .json)
    or MCAP logs and folders, whose metrics are computed on the way. For every
    group (default: every uncertainty condition), each measure and each
    policy other than the reference: n, medians, U, p, the rank-biserial
    effect size and the paper's marker. See docs/compare.md.

    Exit codes: 0 ok, 1 no approach could be read, 2 usage error (including
    an existing --out without --force, an unknown --reference, or no input
    exists), 3 some inputs were skipped or a run is incomplete. The same
    trial given twice is counted once.

    \b
    Examples:
      sbc compare runs/smoke/metrics.csv
      sbc compare runs/smoke --holm --format json --out runs/smoke/compare.json
      sbc compare exp.csv --by intent_tau_s,autonomy_offset_m --thresholds exp
      sbc compare m.csv --by participant --measure helpfulness --format csv
      sbc compare sample_logs/experiment --experiment
    """
    if out is not None:
        fmt = output_format(out, ("text", "csv", "json"), fmt if explicit("fmt") else None,
                            default=fmt)
    check_outputs([out], force, inputs)
    config = load_config(config_path) if config_path is not None else None
    mapping = load_mapping(mapping_path) if mapping_path is not None else None
    ctx = click.get_current_context()
    given = {n: ctx.get_parameter_source(n) != click.core.ParameterSource.DEFAULT
             for n in ("by", "thresholds")}
    if experiment and not given["thresholds"]:
        thresholds = "exp"
    if experiment and not given["by"]:
        by = "condition"
    parse_thresholds(thresholds, config or Config())  # a usage error before any reading
    questionnaires = find_questionnaires(inputs) if experiment else []
    tables_and_logs = [p for p in inputs if not is_questionnaire(p)]
    loaded = gather(tables_and_logs or list(inputs), config, mapping)
    refuse_inputs([out], loaded.files)
    levels = parse_thresholds(thresholds, loaded.config)
    group_by = parse_columns(by, DEFAULT_GROUP_BY) if by.strip() else ()
    chosen = parse_columns(measures, DEFAULT_MEASURES)

    table, skipped = loaded.table, list(loaded.skipped)
    scores: CompareResult | None = None
    order: list[str] = []
    if experiment:
        table, lost, scores, order = _experiment(loaded.table, loaded.config, questionnaires,
                                                 group_by, reference, levels, holm)
        skipped += lost
    warn_skipped(skipped)
    warn_incomplete(loaded.incomplete)
    if len(table) == 0:
        n = len(skipped)
        fail(f"no {'experiment ' if experiment else ''}approaches to compare"
             + (f" ({n} input(s) skipped)" if n else ""), EXIT_FAILURE)
    present = set(table["policy"].dropna().astype(str))
    if reference not in present:
        raise ConfigError(f"--reference {reference!r}: no such policy in the inputs (they "
                          f"have {', '.join(sorted(present)) or 'none'})")
    result = compare(table, measures=chosen, group_by=group_by, reference=reference,
                     thresholds=levels, correction="holm" if holm else None)
    if experiment:
        result = sort_by_condition(result, order)
    for w in result.warnings:
        warn(f"warning: {w}")
    code = EXIT_PARTIAL if loaded.partial or skipped else EXIT_OK

    if fmt == "json":
        text = json_output(result, list(inputs), skipped, code, scores)
    elif fmt == "csv":
        text = (result.tests if which == "tests" else result.success).to_csv(index=False)
    else:
        text = text_output(result) + ("\nQuestionnaire portions (higher is better)\n"
                                      + text_output(scores, success=False)
                                      if scores is not None else "")
    if out is not None:
        write_text(out, text)
        warn(f"wrote {out} ({len(result.tests)} tests, {len(result.success)} success rows)")
    else:
        click.echo(text, nl=False)
    if code:
        click.get_current_context().exit(code)
