"""`run_experiment()`: the paper's experiment protocol for one participant, resumable.

The design (the paper's Experiment Setup): the conditions of `[experiment]`
(LL, LH, HL, HH = intent 5/10 s x autonomy 1/3 cm by default) times the
policies of `[protocol]`, one trial each, in a random order drawn from
(seed, participant id) and recorded. Each condition's draws (autonomy
offset directions, wrong bolts, the three bolts of its trials) come from
(seed, condition) alone, so every participant and every policy meets the
same environment, as the paper made it "identical ... across all
participants and three arbitration policies". The robot's sigma estimates
come from the sweep's calibration run at the conditions' levels
(`sbc_cli.sim.calibration.experiment_estimates`). Every live trial's
approaches end by the sweep's outcome rule with the experimenter's
overrides (`Config.for_experiment()`: `[experiment] stuck_window` and
`time_limit` in place of `[trial]`'s), in `sbc experiment` and `sbc teleop`
alike. The synthetic participant (`sbc_cli.teleop.participant`) runs the
same plan, draws and rules.

The session folder holds `manifest.json` (the plan and what is done, with
each log's SHA-256), `logs/` and, once a questionnaire is answered,
`questionnaire.csv` (a session without a questionnaire has none). The
manifest is rewritten atomically after every trial and every
questionnaire, so an interrupt loses at most the trial under way, and
running the same command again resumes at the first trial not done. What
an existing session folder means (resumed, refused, `--force`) and every
write of its manifest go through `sbc_cli.files.lifecycle` (`SESSION`).
This module owns the plan; the loop is `sbc_cli.teleop.session`.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sbc_cli import __version__
from sbc_cli.config import Config
from sbc_cli.errors import ConfigError, OutputExistsError, SbcError, Status
from sbc_cli.files.atomic import check_outputs
from sbc_cli.files.lifecycle import SESSION, OutputFolder, existing_manifest, prepare_output
from sbc_cli.files.manifest import SESSION_FORMAT, verify_run
from sbc_cli.files.questionnaire import QUESTIONNAIRE_NAME, read_answer_rows, write_answer_rows
from sbc_cli.model.policies import Estimates, resolve_policy
from sbc_cli.sim.approach import ApproachPlan
from sbc_cli.sim.calibration import experiment_estimates
from sbc_cli.sim.design import STREAM_EXPERIMENT, STREAM_ORDER, draw_set, stream
from sbc_cli.teleop.questionnaire import Questioner
from sbc_cli.teleop.session import LiveSession, TrialSpec

__all__ = [
    "MANIFEST_FORMAT",
    "ExperimentCondition",
    "ExperimentResult",
    "experiment_conditions",
    "condition_estimates",
    "condition_plans",
    "trial_order",
    "participant_plan",
    "trial_metadata",
    "run_experiment",
    "TeleopResult",
    "run_teleop",
]

MANIFEST_FORMAT = SESSION_FORMAT


@dataclass(frozen=True)
class ExperimentCondition:
    """One experiment condition: its label, wrong-target period and autonomy offset."""

    index: int
    label: str
    tau: float
    offset: float


def experiment_conditions(config: Config) -> list[ExperimentCondition]:
    """The conditions of `[experiment]`, in config order."""
    e = config.experiment
    return [ExperimentCondition(i, label, float(tau), float(off)) for i, (label, tau, off)
            in enumerate(zip(e.conditions, e.condition_intent_s, e.condition_autonomy_m,
                             strict=True))]


def condition_estimates(config: Config, bolts: np.ndarray, home_tip: np.ndarray, seed: int
                        ) -> dict[str, Estimates]:
    """sigma_n and sigma_a of each condition from the sweep's calibration run at its levels."""
    return experiment_estimates(config, bolts, home_tip, seed)[0]


def condition_plans(config: Config, bolts: np.ndarray, seed: int,
                    condition: ExperimentCondition) -> tuple[ApproachPlan, ...]:
    """The approaches of a condition's trials: draws from (seed, condition) only."""
    rng = stream(seed, STREAM_EXPERIMENT, condition.index)
    draw = draw_set(rng, config, bolts, condition.tau, condition.offset)
    chosen = rng.choice(len(bolts), size=config.protocol.bolts_per_trial, replace=False)
    return tuple(draw.plans[int(b)] for b in chosen)


def _participant_key(participant: str) -> int:
    return int(hashlib.sha256(participant.encode()).hexdigest()[:8], 16)


def trial_order(seed: int, participant: str, n: int) -> list[int]:
    """The participant's random order of the n design cells (seeded, recorded)."""
    rng = stream(seed, STREAM_ORDER, _participant_key(participant))
    return [int(k) for k in rng.permutation(n)]


def trial_metadata(config: Config, spec_policy: str, cond: ExperimentCondition,
                   est: Estimates, bolts: np.ndarray, seed: int) -> dict[str, Any]:
    """The `sbc.session` keys every teleop log carries (docs/teleop.md)."""
    return {"source": "sbc teleop", "policy": spec_policy, "condition": cond.label,
            "intent_tau_s": cond.tau, "autonomy_offset_m": cond.offset, "seed": seed,
            "sigma_n": est.sigma_n, "sigma_a": est.sigma_a, "intent_model": "injected",
            "mode": config.trial.mode, "rate_hz": config.trial.rate_hz,
            "success_radius": config.trial.success_radius, "bolts": bolts.tolist(),
            "depth": config.teleop.depth, "config": config.to_json(),
            "config_digest": config.digest()}


@dataclass
class ExperimentResult:
    """What `run_experiment` did."""

    out: Path
    manifest: Path
    participant: str
    done: list[dict[str, Any]] = field(default_factory=list)
    resumed_from: int = 0
    complete: bool = False
    interrupted: str | None = None

    @property
    def status(self) -> Status:
        """A session that ended with trials or questionnaires not done is incomplete."""
        n = len(self.done)
        return Status(incomplete=[] if self.complete else [
            (self.out, f"incomplete session: {n} trial(s) recorded; run the same command "
                       "again to resume")])


def _log_relpath(order: int, condition: str, policy: str) -> str:
    safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in policy)
    return f"logs/trial{order:02d}_{condition}_{safe}.mcap"


def participant_plan(config: Config, participant: str, seed: int) -> list[dict[str, Any]]:
    """The participant's trials in run order: trial_order, trial (design cell), condition,
    policy and the log's path in the session folder."""
    conds = experiment_conditions(config)
    cells = [(c, p) for c in conds for p in config.protocol.policies]
    order = trial_order(seed, participant, len(cells))
    return [{"trial_order": j, "trial": k, "condition": cells[k][0].label,
             "policy": cells[k][1], "path": _log_relpath(j, cells[k][0].label, cells[k][1])}
            for j, k in enumerate(order)]


def _check_config(config: Config) -> None:
    e, p = config.experiment, config.protocol
    if len(p.statement_texts) != e.statements:
        raise ConfigError(f"protocol.statement_texts has {len(p.statement_texts)} statements, "
                          f"experiment.statements says {e.statements}")
    for name in p.policies:
        resolve_policy(name)


def _open_session(out: Path, participant: str, seed: int, config: Config,
                  force: bool) -> OutputFolder:
    """The session folder, through the one output lifecycle (`sbc_cli.files.lifecycle`).

    A folder holding this participant's session (same seed and config) is
    resumed, its recorded logs verified by SHA-256; one holding another
    session is refused unless force, which removes the old session's own
    files (manifest, logs, questionnaire) so they cannot be mistaken for the
    new session's. `OutputFolder.manifest` is the session to resume, or None.
    """
    old = existing_manifest(out, SESSION)
    resume = old is not None and not force
    if old is not None and resume:
        data = old.data
        same = (data.get("participant"), data.get("seed"), data.get("config_digest"))
        if same != (participant, seed, config.digest()):
            raise OutputExistsError(
                f"{old.path}: a session of participant {data.get('participant')!r} (seed "
                f"{data.get('seed')}, config {data.get('config_digest')}) is there; resume it "
                "with the same participant, seed and config, or use --force to start over")
    folder = prepare_output(out, SESSION, force=force, resume=resume)
    if folder.manifest is not None:
        recorded = folder.manifest.written
        for log, _why in verify_run(folder.manifest).problems:
            if log.relative_to(out).as_posix() in recorded:
                raise SbcError(f"{log}: missing or changed since it was recorded; the session "
                               "cannot be resumed safely (move the folder aside)")
    return folder


def _ask(questioner: Questioner | None, config: Config, participant: str, cell: dict[str, Any],
         rows: list[dict[str, Any]], qpath: Path) -> bool:
    if questioner is None:
        return False
    e = config.experiment
    answers = questioner.ask(config.protocol.statement_texts, e.likert_min, e.likert_max,
                             f"Trial {cell['trial_order'] + 1} done - questionnaire")
    rows[:] = [r for r in rows if str(r["trial"]) != str(cell["trial"])]
    rows.extend({"participant": participant, "condition": cell["condition"],
                 "policy": cell["policy"], "trial": cell["trial"], "statement": k,
                 "agreement": a} for k, a in enumerate(answers, start=1))
    write_answer_rows(qpath, rows)
    return True


def run_experiment(out: str | Path, participant: str, config: Config,
                   session_factory: Callable[[], LiveSession], seed: int = 0,
                   questioner: Callable[[LiveSession], Questioner] | None = None,
                   force: bool = False,
                   progress: Callable[[str], None] | None = None) -> ExperimentResult:
    """Run (or resume) one participant's session into the folder `out`.

    Args:
        out: the session folder; resumed when it holds this participant's manifest.
        participant: the lab's participant id (free text; no personal data).
        config: the validated config.
        session_factory: opens the scene, device and window (called once).
        seed: the experiment seed (conditions' draws and the trial order).
        questioner: builds, from the open session, what asks the statements after each
            trial (None: no questionnaire).
        force: start over in a folder that holds a session.
        progress: called with one line per trial.
    """
    if not participant.strip():
        raise ConfigError("--participant must not be empty")
    _check_config(config)
    folder = _open_session(Path(out), participant, seed, config, force)
    result = ExperimentResult(out=folder.path, manifest=folder.manifest_path,
                              participant=participant)
    qpath = folder.path / QUESTIONNAIRE_NAME
    with session_factory() as session:
        conds = {c.label: c for c in experiment_conditions(config)}
        if folder.manifest is None:
            manifest = _new_manifest(config, participant, seed, session, conds)
            rows: list[dict[str, Any]] = []
            folder.make()
        else:
            manifest = dict(folder.manifest.data)
            rows = list(read_answer_rows(qpath))
            result.resumed_from = len(manifest["done"])
        folder.write_manifest(manifest)
        result.done = manifest["done"]
        ask = questioner(session) if questioner is not None else None
        _run_cells(session, manifest, folder, conds, config, participant, seed, ask,
                   rows, qpath, result, progress)
    return result


def _new_manifest(config: Config, participant: str, seed: int, session: LiveSession,
                  conds: dict[str, ExperimentCondition]) -> dict[str, Any]:
    """A new session's manifest: the conditions' estimates and bolts, the trial order."""
    bolts = session.bolts
    est = condition_estimates(config, bolts, np.asarray(session.scene.home_tip), seed)
    return {
        "format": MANIFEST_FORMAT, "format_version": "1", "tool_version": __version__,
        "participant": participant, "seed": seed, "config": config.to_dict(),
        "config_digest": config.digest(), "device": config.teleop.device,
        "conditions": [{"label": c.label, "intent_tau_s": c.tau,
                        "autonomy_offset_m": c.offset, "sigma_n": est[c.label].sigma_n,
                        "sigma_a": est[c.label].sigma_a,
                        "bolts_in_trial": [p.bolt for p in condition_plans(
                            config, bolts, seed, c)]} for c in conds.values()],
        "policies": list(config.protocol.policies),
        "order": participant_plan(config, participant, seed), "done": [], "complete": False,
    }


def _run_cells(session: LiveSession, manifest: dict[str, Any], folder: OutputFolder,
               conds: dict[str, ExperimentCondition], config: Config, participant: str,
               seed: int, questioner: Questioner | None, rows: list[dict[str, Any]],
               qpath: Path, result: ExperimentResult,
               progress: Callable[[str], None] | None) -> None:
    bolts = session.bolts
    est = {c["label"]: Estimates(c["sigma_n"], c["sigma_a"]) for c in manifest["conditions"]}
    done = {rec["trial"]: rec for rec in manifest["done"]}
    n = len(manifest["order"])
    for cell in manifest["order"]:
        rec = done.get(cell["trial"])
        if rec is None:
            cond = conds[cell["condition"]]
            meta = {**trial_metadata(config, cell["policy"], cond, est[cond.label], bolts,
                                     seed),
                    "session_kind": "experiment", "participant": participant,
                    "trial": cell["trial"], "trial_order": cell["trial_order"]}
            spec = TrialSpec(cell["policy"], cond.tau, cond.offset, est[cond.label],
                             condition_plans(config, bolts, seed, cond), meta,
                             label=f"trial {cell['trial_order'] + 1} of {n}",
                             rules=config.for_experiment())
            res = session.run_trial(spec, folder.path / cell["path"])
            rec = {**cell, "size": res.size, "sha256": res.sha256,
                   "outcomes": list(res.outcomes), "durations": list(res.durations),
                   "questionnaire": False}
            manifest["done"].append(rec)
            folder.write_manifest(manifest)
            if progress is not None:
                progress(f"trial {cell['trial_order'] + 1}/{n} ({cell['condition']}): "
                         + ", ".join(res.outcomes))
        if not rec["questionnaire"] and questioner is not None:
            rec["questionnaire"] = _ask(questioner, config, participant, cell, rows, qpath)
            folder.write_manifest(manifest)
    manifest["complete"] = len(manifest["done"]) == n and (
        questioner is None or all(r["questionnaire"] for r in manifest["done"]))
    folder.write_manifest(manifest)
    result.complete = bool(manifest["complete"])


@dataclass(frozen=True)
class TeleopResult:
    """What `run_teleop` wrote."""

    path: Path
    condition: str
    policy: str
    bolts: tuple[int, ...]
    outcomes: tuple[str, ...]
    durations: tuple[float, ...]
    n_steps: int
    size: int

    @property
    def status(self) -> Status:
        """A trial that returned wrote its whole log: nothing is left out."""
        return Status()


def run_teleop(out: str | Path, config: Config, session_factory: Callable[[], LiveSession],
               policy: str = "bell", condition: str | None = None, seed: int = 0,
               bolts: tuple[int, ...] | None = None, force: bool = False) -> TeleopResult:
    """One live trial of one policy in one experiment condition, written to the log `out`.

    Args:
        out: the log file (.mcap); refused if it exists and not force.
        config: the validated config.
        session_factory: opens the scene, device, window and stream.
        policy: built-in, entry-point or module:function policy.
        condition: an `[experiment]` condition label (default: the first).
        seed: the seed of the condition's draws (as in `sbc experiment`).
        bolts: the bolts to approach, in order (default: the condition's draw).
        force: overwrite `out`.
    """
    path = Path(out)
    check_outputs([path], force)
    resolve_policy(policy)
    conds = {c.label: c for c in experiment_conditions(config)}
    label = condition or next(iter(conds))
    if label not in conds:
        raise ConfigError(f"--condition {label!r}: not one of {', '.join(conds)} "
                          "(experiment.conditions)")
    cond = conds[label]
    with session_factory() as session:
        b = session.bolts
        est = condition_estimates(config, b, np.asarray(session.scene.home_tip), seed)
        plans = condition_plans(config, b, seed, cond)
        if bolts is not None:
            bad = [k for k in bolts if not 0 <= k < len(b)]
            if bad:
                raise ConfigError(f"--bolts: {bad} outside 0..{len(b) - 1}")
            every = draw_set(stream(seed, STREAM_EXPERIMENT, cond.index), config, b, cond.tau,
                             cond.offset).plans
            plans = tuple(every[k] for k in bolts)
        meta = {**trial_metadata(config, policy, cond, est[label], b, seed),
                "session_kind": "teleop"}
        spec = TrialSpec(policy, cond.tau, cond.offset, est[label], plans, meta,
                         label="teleop trial", rules=config.for_experiment())
        res = session.run_trial(spec, path)
    return TeleopResult(path, label, policy, tuple(p.bolt for p in plans), res.outcomes,
                        res.durations, res.n_steps, res.size)
