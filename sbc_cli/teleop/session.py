"""A live shared-control trial: device -> shared control -> MICO scene, logged, viewed, streamed.

`LiveSession` owns one scene, one device, the optional window and the
optional Foxglove stream for a whole session; `run_trial` runs one trial
(one policy, one condition, a few bolts as independent approaches from the
home pose) at the control rate and writes it as one sbc log, the sweep's
format with `source = sbc teleop`. Each step reads the tip, polls the
device, builds the participant's command in the camera plane, lets
`SharedControl` (the sweep's engine, a batch of one) decide the robot
side and the outcome, logs and draws the
step, and commands the tip. A stop request (Esc, window close, the stop
button) raises `SessionInterruptedError` and the trial's log is dropped, so an
interrupted trial never leaves a file. This module owns the loop's timing
and wiring, not the model's math or the protocol.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sbc_cli.config import Config
from sbc_cli.errors import SbcError
from sbc_cli.logs.writer import SessionLogWriter, vec
from sbc_cli.model.policies import Estimates, resolve_policy
from sbc_cli.sim.approach import ApproachPlan
from sbc_cli.teleop.control import CameraFrame, SharedControl, human_command
from sbc_cli.teleop.devices import Device, Observation, PygameEvents, open_device

__all__ = ["SessionInterruptedError", "TrialSpec", "TrialOutcome", "LiveSession"]


class SessionInterruptedError(SbcError):
    """The participant or operator stopped the session."""


@dataclass(frozen=True)
class TrialSpec:
    """One trial to run: the policy, the condition's draws, the bolts, the log's metadata."""

    policy: str
    tau: float
    offset: float
    estimates: Estimates
    plans: tuple[ApproachPlan, ...]  # one per bolt of the trial, in order
    metadata: dict[str, Any] = field(default_factory=dict)
    label: str = ""  # shown to the participant (never the policy)
    # the config whose trial rules end the approaches (the protocol gives the
    # experimenter's, `Config.for_experiment()`); None: the session's own
    rules: Config | None = None


@dataclass(frozen=True)
class TrialOutcome:
    """What one trial wrote."""

    path: Path
    outcomes: tuple[str, ...]
    durations: tuple[float, ...]
    n_steps: int
    size: int
    sha256: str


class LiveSession:
    """Scene, device, window and stream of one session.

    Args:
        config: the validated config (`[teleop]` picks the device and view).
        view: open the live window (SDL's dummy video driver works headless).
        live_port: start the Foxglove WebSocket server on this port (None: no stream).
        foxglove_log: also write the Foxglove channels into each log.
        realtime: pace steps at the control rate (False: as fast as possible, for tests).
    """

    def __init__(self, config: Config, view: bool = True, live_port: int | None = None,
                 foxglove_log: bool = False, realtime: bool = True):
        from sbc_cli.scene.mico import MicoScene
        from sbc_cli.scene.visuals import mico_visuals

        self.config, self.realtime = config, realtime
        tc = config.teleop
        self.scene = MicoScene(config.scene, mode=config.trial.mode, dt=config.dt,
                               substeps=config.trial.dynamic_substeps,
                               max_turn_rate=config.scene.max_turn_rate)
        self.model, self.environment = mico_visuals(self.scene)
        self.camera = CameraFrame.from_view(self.scene.camera()[0])
        self.events: PygameEvents | None = None
        self.view: Any = None
        self.live: Any = None
        self.fox: Any = None
        try:
            if view or tc.device in ("keyboard", "joystick"):
                self.events = PygameEvents(display=view)
            if view:
                from sbc_cli.teleop.view import LiveView

                assert self.events is not None
                self.view = LiveView(self.events, self.scene, self.model, tc.view_width,
                                     tc.view_height, tc.show_robot_input)
            self.device: Device = open_device(tc, self.events)
            if foxglove_log or live_port is not None:
                from sbc_cli.logs.foxglove import FoxgloveScene

                self.fox = FoxgloveScene(self.model, self.environment)
            if live_port is not None:
                from sbc_cli.teleop.live import LiveStream

                self.live = LiveStream(self.fox, live_port)
                self.live.arm(0)
        except BaseException:
            self.close()
            raise
        self.foxglove_log = foxglove_log

    @property
    def bolts(self) -> np.ndarray:
        return np.asarray(self.scene.bolts, dtype=float)

    def _pump(self) -> None:
        if self.events is not None:
            self.events.pump()
            if self.events.quit:
                raise SessionInterruptedError("stopped by the participant (Esc or window closed)")

    def pause(self, lines: list[str]) -> None:
        """Show a message between approaches for `teleop.pause_s` (real time only)."""
        if self.view is None or not self.realtime:
            return
        self.view.message(lines)
        end = time.monotonic() + self.config.teleop.pause_s
        while time.monotonic() < end:
            self._pump()
            time.sleep(0.02)

    def run_trial(self, spec: TrialSpec, path: Path) -> TrialOutcome:
        """Run every approach of one trial and write its log atomically to `path`."""
        policy = resolve_policy(spec.policy)
        control = SharedControl(spec.rules or self.config, policy, spec.policy, spec.estimates,
                                self.scene)
        meta = {**spec.metadata, "device": self.device.name,
                "bolts_in_trial": [p.bolt for p in spec.plans]}
        fox = self.fox if self.foxglove_log else None
        outcomes, durations, n_steps, clock = [], [], 0, 0
        dt_ns = round(1e9 / self.config.trial.rate_hz)
        with SessionLogWriter(path, meta, foxglove=fox) as log:
            for k, plan in enumerate(spec.plans):
                self.pause([spec.label, f"approach {k + 1} of {len(spec.plans)}",
                            "steer to the green ring"])
                outcome, duration, steps = self._approach(control, plan, k, log, clock, dt_ns,
                                                          spec.label)
                outcomes.append(outcome)
                durations.append(duration)
                n_steps += steps
                clock += steps * dt_ns
        data = path.read_bytes()
        return TrialOutcome(path, tuple(outcomes), tuple(durations), n_steps, len(data),
                            hashlib.sha256(data).hexdigest())

    def _approach(self, control: SharedControl, plan: ApproachPlan, k: int, log: Any,
                  t0: int, dt_ns: int, label: str) -> tuple[str, float, int]:
        cfg, scene = self.config, self.scene
        rate, dt = cfg.trial.rate_hz, cfg.dt
        speed = cfg.teleop.speed_scale * cfg.human.speed
        true, true_v = plan.true, vec(plan.true)
        start = {"approach": k, "event": "start", "bolt": plan.bolt, "t": 0.0, "true": true_v,
                 "outcome": None, "duration": None}
        self._event(log, t0, start)
        tip = control.start(plan)
        i = 0
        wall0 = time.monotonic()
        while True:
            t, ns = i * dt, t0 + i * dt_ns
            self._pump()
            polled = self.device.poll(Observation(t, tip, true, self.camera.x, self.camera.y))
            if polled.quit:
                raise SessionInterruptedError("stopped by the participant (stop button)")
            x = human_command(polled.axes, self.camera, tip, true, speed, cfg.teleop.depth, rate)
            q = scene.joint_positions()  # the arm as it is at this step, before it moves
            rec, outcome = control.step(x)
            y, m, nid, npos = rec.y[0], rec.m[0], int(rec.nominal_id[0]), rec.nominal[0]
            alpha, ci, ca = float(rec.alpha[0]), float(rec.conf_in[0]), float(rec.conf_au[0])
            if rec.changed[0]:
                if log.foxglove is not None:
                    log.scene_update(ns, npos, true)
                if self.live is not None:
                    self.live.targets(ns, npos, true)
            log.write_step(ns, k, t, tip, x, y, m, alpha, ci, ca, nid, npos, plan.bolt, true)
            if log.foxglove is not None:
                log.transforms(ns, q)
            self._show(ns, k, t, tip, x, rec, plan, q, label)
            if outcome is not None:
                self._event(log, ns, {**start, "event": "end", "t": t, "outcome": outcome,
                                      "duration": t})
                return outcome, t, i + 1
            tip = control.tip
            i += 1
            if self.realtime:
                wait = wall0 + i * dt - time.monotonic()
                if wait > 0:
                    time.sleep(wait)

    def _event(self, log: Any, ns: int, record: dict[str, Any]) -> None:
        log.approach_event(ns, record)
        if self.live is not None:
            self.live.approach_event(ns, record)

    def _show(self, ns: int, k: int, t: float, tip: Any, x: Any, rec: Any, plan: ApproachPlan,
              q: Any, label: str) -> None:
        y, m = rec.y[0], rec.m[0]
        if self.view is not None:
            self.view.draw(tip, plan.true, x, y, m, f"{label}  approach {k + 1}  {t:5.1f} s")
        if self.live is not None:
            record = {"approach": k, "t": t, "tip": vec(tip), "x": vec(x), "y": vec(y),
                      "m": vec(m), "alpha": float(rec.alpha[0]),
                      "conf_in": float(rec.conf_in[0]), "conf_au": float(rec.conf_au[0]),
                      "nominal_id": int(rec.nominal_id[0]), "nominal": vec(rec.nominal[0]),
                      "true_id": plan.bolt, "true": vec(plan.true)}
            self.live.step(ns, record, q)

    def close(self) -> None:
        """Close the stream, the device, the window and the scene."""
        for part in (self.live, getattr(self, "device", None), self.events):
            if part is not None:
                part.close()
        self.scene.close()

    def __enter__(self) -> LiveSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
