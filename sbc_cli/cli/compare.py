"""`sbc compare`: parse options, call `gather` and `comparisons`, print or write the result.

The command owns the option syntax and the three output formats (a text
table, CSV of one table, the JSON of docs/compare.md, built by
`sbc_cli.stats.comparisons.compare_document`); its exit code is the one rule
of the inputs' and comparisons' `Status` (`sbc_cli.cli.common.finish`): 0
when every input was used, 3 when some were skipped, 1 when no approach could
be read, 2 for usage errors (unknown column, bad thresholds, an existing
--out without --force). What is compared, simulated or experiment rows, and
the statistics are `sbc_cli.stats.comparisons` and `sbc_cli.stats.compare`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from sbc_cli.cli.common import (
    explicit,
    finish,
    handle_errors,
    one_line,
    warn,
    warn_incomplete,
    warn_skipped,
)
from sbc_cli.cli.options import (
    config_option,
    force_option,
    format_option,
    mapping_option,
    out_option,
    strict_option,
)
from sbc_cli.config import load_config
from sbc_cli.errors import ConfigError, Status
from sbc_cli.files.atomic import check_outputs, refuse_inputs, write_text
from sbc_cli.files.formats import output_format
from sbc_cli.model.names import REFERENCE_POLICY
from sbc_cli.stats.defaults import DEFAULT_GROUP_BY, DEFAULT_MEASURES

if TYPE_CHECKING:
    import pandas as pd

    from sbc_cli.metrics.gather import Gathered
    from sbc_cli.stats.compare import CompareResult, CompareSpec

__all__ = ["compare_command", "parse_columns", "parse_thresholds", "text_output"]


def parse_columns(values: tuple[str, ...] | str | None, default: tuple[str, ...]
                  ) -> tuple[str, ...]:
    """Comma-separated (and/or repeated) column names; None gives the default."""
    if values is None or values == ():
        return default
    parts = [values] if isinstance(values, str) else list(values)
    return tuple(c.strip() for part in parts for c in part.split(",") if c.strip())


def parse_thresholds(text: str) -> tuple[float, float] | str:
    """'sim', 'exp' (the config's stats thresholds, kept as the key) or 'P1,P2'."""
    key = text.strip().lower()
    if key in ("sim", "exp"):
        return key
    try:
        t0, t1 = (float(v) for v in key.split(","))
    except ValueError:
        raise ConfigError(f"--thresholds: cannot read {text!r} (use sim, exp or e.g. "
                          "0.01,0.05)") from None
    if not 0 < t0 <= t1 <= 1:
        raise ConfigError(f"--thresholds: need 0 < P1 <= P2 <= 1, got {text!r}")
    return (t0, t1)


def _cell(v: Any, spec: str) -> str:
    import pandas as pd

    if v is None or v is pd.NA:
        return "-"
    if isinstance(v, float):
        return "-" if v != v else format(v, spec)
    return one_line(str(v)) if str(v) != "" else "''"


def _text_table(df: pd.DataFrame, specs: dict[str, str]) -> str:
    import pandas as pd

    shown = pd.DataFrame({c: [_cell(v, specs.get(c, "")) for v in df[c]] for c in df.columns})
    result: str = shown.to_string(index=False)
    return result


def text_output(result: CompareResult, success: bool = True) -> str:
    """The human tables printed on stdout (`success`: with the success-rate table)."""
    from sbc_cli.stats.compare import CI_LEVEL, CI_METHOD
    from sbc_cli.stats.nested import NESTED_TESTS

    t0, t1 = result.thresholds
    corr = ", Holm-adjusted" if result.correction == "holm" else ""
    used = result.tests_used
    what = "Mann-Whitney U (two-sided)" if used in ([], ["mannwhitneyu"]) else \
        "Two-sided tests (column test: " + "; ".join(f"{t} = {NESTED_TESTS[t]}" for t in used) \
        + ")"
    lines = [
        f"{what} of each policy against {result.reference!r}{corr}; "
        f"marker: dot p < {t0:g}, circle p < {t1:g}, else cross; none = no test",
        "r = 1 - 2U/(n_policy n_reference) (paired rows: matched-pairs r): r > 0 when the "
        "policy's values are smaller",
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


def _gathered(inputs: tuple[Path, ...], config_path: Path | None,
              mapping_path: Path | None) -> Gathered:
    """The per-approach table of the inputs (questionnaires are read with the experiment)."""
    from sbc_cli.files.questionnaire import is_questionnaire
    from sbc_cli.metrics.gather import gather
    from sbc_cli.recordings.mapping import load_mapping

    return gather([p for p in inputs if not is_questionnaire(p)] or list(inputs),
                  load_config(config_path) if config_path is not None else None,
                  load_mapping(mapping_path) if mapping_path is not None else None)


def _warned(status: Status) -> None:
    """Every input, questionnaire or row not used, and every warning, on stderr."""
    warn_skipped(status.skipped)
    warn_incomplete(status.incomplete)
    for w in status.warnings:
        warn(f"warning: {w}")


def _rendered(fmt: str, which: str, result: CompareResult, scores: CompareResult | None,
              data: str, inputs: list[Path], status: Status, strict: bool = False) -> str:
    """The output in `fmt`: the JSON document (`compare_document`, with the inputs and
    what `status` skipped), one CSV table, or the text tables."""
    if fmt == "json":
        from sbc_cli.stats.comparisons import compare_document

        doc = compare_document(result, inputs, status, questionnaires=scores, data=data,
                               strict=strict)
        return json.dumps(doc, indent=2, allow_nan=False) + "\n"
    if fmt == "csv":
        csv: str = (result.tests if which == "tests" else result.success).to_csv(index=False)
        return csv
    return f"{data}\n" + text_output(result) + (
        "\nQuestionnaire portions (higher is better)\n" + text_output(scores, False)
        if scores is not None else "")


def _spec(by: str, measures: tuple[str, ...], reference: str, thresholds: str,
          holm: bool, test: str = "auto") -> CompareSpec:
    from sbc_cli.stats.compare import CompareSpec

    return CompareSpec(
        measures=parse_columns(measures, ()) or None,
        group_by=parse_columns(by, ()) if explicit("by") else None,
        reference=reference,
        thresholds=parse_thresholds(thresholds) if explicit("thresholds") else None,
        correction="holm" if holm else None, test=test)


@click.command("compare")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--by", "by", default=",".join(DEFAULT_GROUP_BY), show_default=True,
              help="Comma-separated columns of the table to group by; '' for none. Default "
                   "for experiment sessions: condition.")
@click.option("--measure", "measures", multiple=True,
              help="Column to compare (repeatable or comma-separated). "
                   f"Default: {','.join(DEFAULT_MEASURES)}.")
@click.option("--reference", default=REFERENCE_POLICY, show_default=True,
              help="Policy every other policy is tested against.")
@click.option("--thresholds", default="sim", show_default=True,
              help="Marker thresholds: sim, exp or P1,P2; sim/exp are [stats] sim_thresholds "
                   "and exp_thresholds of the config (experiment sessions: exp by default).")
@click.option("--holm", is_flag=True, help="Holm correction across all tests of the output.")
@format_option("text", "csv", "json", help="Output format; with --out, the extension (.txt, "
                                           ".csv, .json) decides.")
@click.option("--table", "which", type=click.Choice(["tests", "success"]), default="tests",
              show_default=True, help="Which table --format csv writes.")
@out_option("Write the output to this file (atomically) instead of stdout.", folder=False,
            required=False)
@click.option("--experiment", is_flag=True,
              help="Compare the experiment sessions (rows with an experiment condition) and "
                   "the questionnaires among the inputs, also beside simulated rows; without "
                   "it, inputs of experiment sessions only are compared so anyway.")
@click.option("--test", "test", type=click.Choice(["auto", "mannwhitney"]), default="auto",
              show_default=True,
              help="Experiment data: auto compares with participants as the unit (paired "
                   "Wilcoxon, or a mixed model); mannwhitney over approaches, as the paper.")
@mapping_option
@config_option
@force_option
@strict_option
@handle_errors
def compare_command(inputs: tuple[Path, ...], by: str, measures: tuple[str, ...],
                    reference: str, thresholds: str, holm: bool, fmt: str, which: str,
                    out: Path | None, experiment: bool, test: str, mapping_path: Path | None,
                    config_path: Path | None, force: bool, strict: bool) -> None:
    """Mann-Whitney U of each policy against the bell-shaped one, and success rates.

    INPUTS are per-approach tables from `sbc metrics` (.csv, .parquet, .json)
    or MCAP logs and folders, whose metrics are computed on the way. For every
    group (default: every uncertainty condition of the simulations, every
    condition of experiment sessions), each measure and each policy other
    than the reference: n, medians, U, p, the rank-biserial effect size and
    the paper's marker. The first line says what data was compared. See
    docs/compare.md.

    Exit codes: 0 ok, 1 no approach could be read, 2 usage error (including
    an existing --out without --force, an unknown --reference, or no input
    exists), 3 some inputs were skipped or a run is incomplete (or, with
    --strict, anything was warned about). The same trial given twice is
    counted once.

    \b
    Examples:
      sbc compare runs/smoke/metrics.csv
      sbc compare runs/smoke --holm --format json --out runs/smoke/compare.json
      sbc compare exp.csv --by intent_tau_s,autonomy_offset_m --thresholds exp
      sbc compare m.csv --by participant --measure helpfulness --format csv
      sbc compare sample_logs/experiment --experiment
    """
    from sbc_cli.files.questionnaire import find_questionnaires
    from sbc_cli.stats.comparisons import comparisons

    if out is not None:
        fmt = output_format(out, ("text", "csv", "json"), fmt if explicit("fmt") else None,
                            default=fmt)
    check_outputs([out], force, inputs)
    spec = _spec(by, measures, reference, thresholds, holm, test)  # usage errors first
    loaded = _gathered(inputs, config_path, mapping_path)
    refuse_inputs([out], loaded.files)
    found = comparisons(loaded.table, loaded.config, find_questionnaires(inputs), spec,
                        part="experiment" if experiment else "auto")
    status = loaded.status + found.status
    _warned(status)
    result, scores, data = found.chosen(spec.reference, len(status.skipped))
    text = _rendered(fmt, which, result, scores, data, list(inputs), status, strict)
    if out is not None:
        write_text(out, text)
        warn(f"wrote {out} ({len(result.tests)} tests, {len(result.success)} success rows)")
    else:
        click.echo(text, nl=False)
    finish(status, strict)
