"""The comparisons of a per-approach table, simulated and experimental, in one call.

`comparisons` splits a gathered table into its simulated rows (those with an
intent and an autonomy level) and its experiment part (rows with an
experiment condition, their trials and the questionnaires,
`experiment_analysis`), and compares each policy with the reference in
both: the simulations per condition at `stats.sim_thresholds`, the
experiment per condition at `stats.exp_thresholds`, unless a `CompareSpec`
says otherwise. It is the one call behind every command that compares:
`sbc compare` prints it, `sbc check` judges it, `sbc report` draws it and
`sbc reproduce` writes it (compare.json) before handing it to the check.
`describe` is the line every command prints about the data it read. This
module owns the split and the choice of defaults; the statistics are
`sbc_cli.stats.compare`, the experiment analysis `sbc_cli.stats.experiment`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from sbc_cli.config import Config
from sbc_cli.errors import ConfigError, NoDataError, Status
from sbc_cli.stats.compare import CompareResult, CompareSpec, compare
from sbc_cli.stats.defaults import DEFAULT_GROUP_BY, DEFAULT_MEASURES
from sbc_cli.stats.experiment import ExperimentData, condition_labels, experiment_analysis

__all__ = ["PARTS", "Comparisons", "compare_document", "comparisons", "describe",
           "describe_table", "simulated_rows"]


def simulated_rows(table: pd.DataFrame) -> pd.DataFrame:
    """Rows with numeric intent and autonomy levels (the simulation's conditions), as ints."""
    if not set(DEFAULT_GROUP_BY) <= set(table.columns):
        return table.iloc[0:0]
    il = pd.to_numeric(table["intent_level"], errors="coerce")
    al = pd.to_numeric(table["autonomy_level"], errors="coerce")
    out = table.loc[il.notna() & al.notna()].copy()
    out["intent_level"] = il[out.index].astype(int)
    out["autonomy_level"] = al[out.index].astype(int)
    return out.reset_index(drop=True)


PARTS = ("both", "simulation", "experiment", "auto")
"""What `comparisons` compares with the caller's spec (see there)."""


@dataclass
class Comparisons:
    """What `comparisons` returns.

    Attributes:
        part: the part the spec was for: "both", "simulation" or "experiment".
        simulated: the rows with condition levels.
        compared: the rows the simulation comparison compared: the simulated rows,
            or every row when the spec groups by other columns.
        simulation: that comparison; None when there is no such row.
        experiment: the experiment rows, trials, questionnaires and their comparisons.
        other: rows in neither part (no condition levels and no experiment condition).
        warnings: the simulation comparison's warnings (the experiment's are its own).
    """

    part: str
    simulated: pd.DataFrame
    compared: pd.DataFrame
    simulation: CompareResult | None
    experiment: ExperimentData
    other: int = 0
    warnings: list[str] = field(default_factory=list)

    def describe(self) -> str:
        """One line on the data read: simulated and experiment approaches."""
        return describe(self.simulated, self.experiment, self.other)

    @property
    def status(self) -> Status:
        """The questionnaires and rows not used, and every warning of both parts."""
        ed = self.experiment
        return Status([*ed.skipped, *ed.dropped], [], [], [*ed.warnings, *self.warnings])

    def chosen(self, reference: str, skipped: int = 0
               ) -> tuple[CompareResult, CompareResult | None, str]:
        """The comparison a command shows (the part compared), the questionnaires' and the
        line on what was compared; `skipped` inputs are named in the failure.

        Raises:
            NoDataError: no approach of that part to compare.
            ConfigError: the reference is none of the compared rows' policies.
        """
        ed = self.experiment
        if self.part == "experiment":
            res, scores, rows, what = ed.compare, ed.score_compare, ed.rows, "the experiment"
        else:
            res, scores, rows = self.simulation, None, self.compared
            what = "the simulated" if self.compared is self.simulated else "all"
        if res is None:
            hint = f" ({skipped} input(s) skipped)" if skipped else ""
            if self.other and self.part != "experiment":
                hint += (f" ({self.other} have neither condition levels nor an experiment "
                         "condition: --by '' compares them as one group)")
            part = "experiment " if self.part == "experiment" else ""
            raise NoDataError(f"no {part}approaches to compare" + hint)
        present = set(rows["policy"].dropna().astype(str)) if "policy" in rows else set()
        if reference not in present:
            raise ConfigError(f"--reference {reference!r}: no such policy in the inputs (they "
                              f"have {', '.join(sorted(present)) or 'none'})")
        by = f"by {', '.join(res.group_by)}" if res.group_by else "as one group"
        extra = " and the questionnaires" if scores is not None else ""
        return res, scores, f"compared: {what} approaches{extra}, {by} (data: {self.describe()})"


def compare_document(result: CompareResult, inputs: Sequence[Path | str], status: Status,
                     questionnaires: CompareResult | None = None, data: str | None = None,
                     strict: bool = False) -> dict[str, Any]:
    """The compare JSON of docs/compare.md, as `sbc compare` and `sbc reproduce` write it:
    `CompareResult.to_json`, the questionnaires' comparison, what was compared (`data`,
    `Comparisons.chosen`), the inputs, what was skipped and the exit code (`status`)."""
    doc = result.to_json()
    if questionnaires is not None:
        doc["questionnaires"] = questionnaires.to_json()
    if data is not None:
        doc["data"] = data
    doc["inputs"] = [str(p) for p in inputs]
    doc["skipped_files"] = status.to_json()["skipped_files"]
    doc["exit_code"] = status.exit_code(strict)
    return doc


def describe(simulated: pd.DataFrame, experiment: ExperimentData | None, other: int = 0) -> str:
    """"N simulated approaches in K condition(s); M experiment approaches in T trial(s) of P
    participant(s), Q questionnaire(s), conditions ..."; "no approaches" when empty."""
    # Every command that reads approaches says which kind it read with this line, so that a
    # folder of experiment sessions is never summarised as if it were a sweep.
    parts = []
    if len(simulated):
        k = len(simulated.drop_duplicates(list(DEFAULT_GROUP_BY)))
        parts.append(f"{len(simulated)} simulated approaches in {k} condition(s)")
    ed = experiment
    if ed is not None and not ed.empty:
        scores = f", {len(ed.scores)} questionnaire(s)" if len(ed.scores) else ""
        parts.append(f"{len(ed.rows)} experiment approaches in {len(ed.trials)} trial(s) of "
                     f"{len(ed.participants)} participant(s){scores}, conditions "
                     f"{', '.join(ed.conditions) or 'none'}")
    if other:
        parts.append(f"{other} other approach(es) (no condition levels, no experiment "
                     "condition)")
    return "; ".join(parts) or "no approaches"


def describe_table(table: pd.DataFrame, config: Config) -> str:
    """`describe` of a per-approach table (no questionnaires), for commands that only read."""
    simulated = simulated_rows(table)
    exp = experiment_analysis(table, config)
    return describe(simulated, exp, max(len(table) - len(simulated) - len(exp.rows), 0))


def comparisons(table: pd.DataFrame, config: Config, questionnaires: Sequence[Path] = (),
                spec: CompareSpec | None = None, *, part: str = "both",
                simulation: CompareResult | None = None) -> Comparisons:
    """Both parts of `table` compared, each policy against the reference.

    Args:
        table: per-approach rows of any kind (docs/metrics.md).
        config: `stats` thresholds, `[experiment]` conditions and scoring.
        questionnaires: questionnaire CSV files (`find_questionnaires`).
        spec: what to compare; unset fields take each part's default: the measures
            present (of completion time, helpfulness, friendliness), grouped by the
            condition levels (simulations) or the condition (experiment), at
            `stats.sim_thresholds` or `stats.exp_thresholds`. Grouped by both
            condition levels, the simulation part compares the rows that have them;
            grouped by anything else, every row of the table.
        part: which part `spec` is for, the other taking its defaults: "both",
            "simulation", "experiment", or "auto": the experiment when the table has
            experiment data and no simulated row, else the simulation.
        simulation: a comparison of exactly the simulated rows, to use as it is.

    Raises:
        CompareError: the spec does not fit the rows (unknown column, bad thresholds).
    """
    if part not in PARTS:
        raise ValueError(f"part must be one of {', '.join(PARTS)}, got {part!r}")
    spec = spec or CompareSpec()
    simulated = simulated_rows(table)
    if part == "auto":
        labelled = (condition_labels(table, config.experiment) != "").any() if len(table) \
            else False
        part = "experiment" if simulated.empty and (labelled or questionnaires) \
            else "simulation"
    default = CompareSpec()
    sim_spec = spec if part in ("both", "simulation") else default
    exp = experiment_analysis(table, config, questionnaires,
                              spec if part in ("both", "experiment") else default)
    by_levels = sim_spec.group_by is None or tuple(sim_spec.group_by) == DEFAULT_GROUP_BY
    rows = simulated if by_levels else table
    if simulation is None and len(rows):
        measures = tuple(m for m in DEFAULT_MEASURES if m in rows.columns) or DEFAULT_MEASURES
        simulation = compare(rows, **sim_spec.arguments(config, measures, DEFAULT_GROUP_BY,
                                                        "sim"))
    return Comparisons(part=part, simulated=simulated, compared=rows, simulation=simulation,
                       experiment=exp, other=max(len(table) - len(simulated) - len(exp.rows), 0),
                       warnings=list(simulation.warnings) if simulation is not None else [])
