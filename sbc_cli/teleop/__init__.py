"""Live teleoperation and the experiment protocol (docs/teleop.md).

`devices` turns a keyboard, SDL joystick, SpaceMouse or script into camera-
plane axes; `control` is one shared-control step with the human input from
a device; `session` runs a live trial (scene, log, window, Foxglove stream);
`view` is the participant's window; `live` the Foxglove WebSocket stream;
`questionnaire` asks the post-trial statements; `protocol` plans and runs a
participant's session (`run_experiment`) or a single trial (`run_teleop`).
pygame-ce, foxglove-sdk and pyspacemouse (the `teleop` extra) load only
when a session opens them, so importing sbc needs none of them.
"""
