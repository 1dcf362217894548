"""Live streaming of a session to Foxglove over foxglove-sdk's WebSocket server (localhost).

`LiveStream` starts the SDK's server on 127.0.0.1 and sends, each step, the
same messages the log carries: `/sbc/step` (sbc's JSON step record with its
JSON schema), `/tf`, the arm and targets, plus `/sbc/commands` (tip and
command arrows). Messages are built by `sbc_cli.logs.foxglove.FoxgloveScene`
so the live picture and the replay agree. It never listens beyond the
loopback address; it must not decide what the session does.
"""

from __future__ import annotations

from typing import Any

from sbc_cli.errors import ConfigError
from sbc_cli.logs.foxglove import (
    ARM_TOPIC,
    COMMANDS_TOPIC,
    SCENE_TOPIC,
    TF_TOPIC,
    FoxgloveScene,
)
from sbc_cli.logs.schema import APPROACH_SCHEMA, APPROACH_TOPIC, STEP_SCHEMA, STEP_TOPIC

__all__ = ["LiveStream"]


class LiveStream:
    """The SDK's WebSocket server and sbc's channels on it.

    Args:
        scene: the session's Foxglove messages.
        port: TCP port on 127.0.0.1 (0 picks a free one).
    """

    def __init__(self, scene: FoxgloveScene, port: int):
        import foxglove
        from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel

        self.scene = scene
        try:
            self.server = foxglove.start_server(name="sbc teleop", host="127.0.0.1", port=port)
        except Exception as e:  # the SDK raises its own error types for a busy port
            raise ConfigError(f"cannot start the Foxglove server on 127.0.0.1:{port}: {e}"
                              ) from None
        self.port = self.server.port
        self._step = foxglove.Channel(STEP_TOPIC, schema=STEP_SCHEMA)
        self._approach = foxglove.Channel(APPROACH_TOPIC, schema=APPROACH_SCHEMA)
        self._tf = FrameTransformsChannel(TF_TOPIC)
        self._arm = SceneUpdateChannel(ARM_TOPIC)
        self._targets = SceneUpdateChannel(SCENE_TOPIC)
        self._commands = SceneUpdateChannel(COMMANDS_TOPIC)

    def arm(self, ns: int) -> None:
        self._arm.log(self.scene.arm(ns), log_time=ns)

    def approach_event(self, ns: int, record: dict[str, Any]) -> None:
        self._approach.log(record, log_time=ns)

    def targets(self, ns: int, nominal: Any, true: Any) -> None:
        self._targets.log(self.scene.targets(ns, nominal, true), log_time=ns)

    def step(self, ns: int, record: dict[str, Any], q: Any) -> None:
        """One control step: the step record, the tf tree and the command arrows."""
        self._step.log(record, log_time=ns)
        self._tf.log(self.scene.transforms(ns, q), log_time=ns)
        tip, x, y, m = (record[k] for k in ("tip", "x", "y", "m"))
        self._commands.log(self.scene.commands(ns, *(_v(v) for v in (tip, x, y, m))),
                           log_time=ns)

    def close(self) -> None:
        for ch in (self._step, self._approach, self._tf, self._arm, self._targets,
                   self._commands):
            ch.close()
        self.server.stop()


def _v(v: dict[str, float]) -> tuple[float, float, float]:
    return v["x"], v["y"], v["z"]
