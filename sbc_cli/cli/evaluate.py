"""`sbc evaluate`: your policies against the paper's three, one scorecard, a CI gate.

The command parses the options, calls `sbc_cli.evaluate.evaluate` and
prints the wins/ties/losses and the files. Exit codes: 0 ok, 1 the gate
failed (each failing policy and measure named on stderr) or a failure,
2 usage error (bad option, policy or config; an existing OUT without
--force or --resume).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import click

from sbc_cli.cli.common import Progress, finish, handle_errors, naming_config, resumed, warn
from sbc_cli.cli.options import (
    config_option,
    force_option,
    format_option,
    jobs_option,
    keep_steps_option,
    out_option,
    quick_option,
    resume_option,
    seed_option,
    sets_option,
)
from sbc_cli.config import load_config
from sbc_cli.model.names import REFERENCE_POLICY
from sbc_cli.sim.defaults import PAPER_SETS, QUICK_SETS

if TYPE_CHECKING:
    from sbc_cli.evaluate import EvaluateResult

__all__ = ["evaluate_command"]


@click.command("evaluate")
@click.argument("policies", nargs=-1)
@click.option("--policies", "policy_files", multiple=True,
              type=click.Path(dir_okay=False, path_type=Path),
              help="A TOML file of [[policy]] tables (function = \"module:function\" and its "
                   "parameters as keys), evaluated beside POLICY...; repeatable.")
@out_option("The run folder (logs/, manifest.json, metrics.csv, scorecard.json, "
            "scorecard.html).", folder=True)
@sets_option(PAPER_SETS, QUICK_SETS, ", the paper's")
@quick_option(QUICK_SETS, "The edit-run loop")
@seed_option()
@jobs_option()
@click.option("--reference", default=REFERENCE_POLICY, show_default=True,
              help="The policy every other one is scored against.")
@click.option("--fail-if-worse", "fail_if_worse", default=None, metavar="MEASURE[,MEASURE]",
              help="Exit 1 when a policy is worse than the reference on one of these "
                   "measures (success, completion_time, friendliness): with an adjusted "
                   "paired p below the significance level over the conditions of a block "
                   "(stratified by condition) or in any condition (--correction), or overall "
                   "by more than --margin.")
@click.option("--margin", "margin", default=None, metavar="MEASURE=VALUE[,...]",
              help="Overall margins of the gate [default: success=0.05 (5 points), "
                   "completion_time=0.5 (s), friendliness=0.05].")
@click.option("--correction", type=click.Choice(["holm", "none"]), default="holm",
              show_default=True,
              help="Correction of the per-condition p values for the number of conditions, "
                   "per policy and measure.")
@keep_steps_option("none", "The scorecard is the same either way.")
@resume_option("Finish an interrupted evaluation in OUT: its logs are verified by SHA-256, "
               "only the missing ones run (with the same policy code and parameters), then "
               "the scorecard is made.")
@format_option("text", "json", help="What to print on stdout.")
@config_option
@force_option
@handle_errors
def evaluate_command(policies: tuple[str, ...], policy_files: tuple[Path, ...], out: Path,
                     sets: int | None, quick: bool, seed: int, jobs: int | None,
                     reference: str, fail_if_worse: str | None, margin: str | None,
                     correction: str, keep_steps: str, resume: bool, fmt: str,
                     config_path: Path | None, force: bool) -> None:
    """Score POLICY... against the paper's three on the paper's protocol.

    Runs every condition with the given policies beside the positive,
    negative and bell-shaped ones, from the same paired sets, and writes
    OUT/scorecard.html (one page) and OUT/scorecard.json: the headline per
    policy and uncertainty block, wins/ties/losses over the conditions
    (paired Wilcoxon tests, Holm), the paper's claims re-asked, the
    policies' alpha and illustration. A policy is a built-in name or
    module:function, with parameters as 'module:function?k=4&d0=0.1' or in
    a TOML file given with --policies. See docs/evaluate.md.

    Exit codes: 0 ok, 1 the gate failed or a failure, 2 usage error.

    \b
    Examples:
      sbc evaluate mylab.policies:sigmoid --quick --out runs/eval
      sbc evaluate 'mylab.policies:sigmoid?k=4' 'mylab.policies:sigmoid?k=8' --out runs/k
      sbc evaluate mylab.policies:sigmoid --quick --fail-if-worse success,friendliness \\
          --out runs/ci
    """
    from sbc_cli.evaluate import evaluate, parse_gate, parse_margins
    from sbc_cli.model.policies import policies_from_toml

    names = list(policies) + [n for f in policy_files for n in policies_from_toml(f)]
    if not names:
        raise click.UsageError("give at least one POLICY or --policies FILE")

    gate = parse_gate(fail_if_worse)
    margins = parse_margins(margin)
    config = load_config(config_path)
    if resume:  # the run's own options, where none is given
        config, sets, seed, keep_steps = resumed(out, config=config, sets=sets, seed=seed,
                                                 keep_steps=keep_steps).values()
    with naming_config(config_path):
        res = evaluate(names, out, config, sets=sets, quick=quick, seed=seed,
                       jobs=jobs,
                       reference=reference, force=force, resume=resume, gate=gate,
                       margins=margins, keep_steps=keep_steps, correction=correction,
                       progress=Progress("simulate"), log=lambda msg: warn(msg))
    _print(res, fmt)
    finish(res.status)


def _print(res: EvaluateResult, fmt: str) -> None:
    """The wins/ties/losses (or the JSON) on stdout; notes and the gate on stderr."""
    card = res.scorecard
    if fmt == "json":
        click.echo(json.dumps(res.to_json(), indent=2, allow_nan=False))
    else:
        click.echo(f"evaluated {', '.join(card.policies)} against {card.reference}: "
                   f"{len(card.conditions)} conditions, {card.sets} set(s), "
                   f"{len(res.table)} approaches")
        for p in card.policies:
            click.echo(f"  {p} against {card.reference}, all conditions (mean per-set "
                       "difference [95 %], stratified paired p):")
            for bt in card.block_tests:
                if (bt.policy, bt.block) == (p, "all"):
                    click.echo(f"    {bt.text()}")
        sets = "" if card.conditions_reachable else (
            f" (not enough sets for one condition: {card.condition_sets_needed} needed)")
        for (p, m), t in card.tallies.items():
            click.echo(f"  {p}  {m} per condition: {len(t['wins'])} win(s), "
                       f"{len(t['ties'])} tie(s), {len(t['losses'])} loss(es){sets}")
        click.echo(f"  scorecard: {res.files['html']}  {res.files['json']}")
    for note in card.notes:
        warn(note)
    if card.gate_measures:
        for part in card.gate_parts():
            warn(f"gate: {part}")
        for g in card.gate:
            warn(f"gate failed: {g.text}")
        if not card.gate:
            warn(f"gate passed ({', '.join(card.gate_measures)})")
