"""The Foxglove layout shipped with sbc (`foxglove-layout.json` beside this module).

`foxglove_layout()` builds it with foxglove-sdk's layout types: a 3D panel on
the robot base frame showing the arm, bolts, targets and (live) the command
arrows, plots of the arbitration weight and confidences and of the tip
position, and the approach events. The shipped file is this function's output
(a test keeps them equal), so opening a log or the live stream with it shows
sbc's channels without setting anything up. It must not touch the logs.
"""

from __future__ import annotations

from importlib import resources

from sbc_cli.logs.foxglove import ARM_TOPIC, COMMANDS_TOPIC, SCENE_TOPIC
from sbc_cli.logs.schema import APPROACH_TOPIC, STEP_TOPIC

__all__ = ["LAYOUT_FILE", "foxglove_layout", "shipped_layout"]

LAYOUT_FILE = "foxglove-layout.json"


def _field(field: str) -> str:
    return f"{STEP_TOPIC}.{field}"


def foxglove_layout() -> str:
    """The layout as Foxglove's layout JSON text."""
    import foxglove.layouts as fl

    scene_topic = fl.BaseRendererSceneUpdateTopicSettings(visible=True)
    three_d = fl.ThreeDeePanel(title="MICO scene", config=fl.ThreeDeeConfig(
        follow_tf="base", fixed_frame="base", follow_mode="follow-none",
        # About the paper's camera: 1.2 m away, 30 degrees above the bolts.
        camera_state=fl.ThreeDeeCameraState(distance=1.2, phi=60.0, theta_offset=100.0,
                                            target=(0.25, -0.2, 0.2), perspective=True),
        topics={t: scene_topic for t in (ARM_TOPIC, SCENE_TOPIC, COMMANDS_TOPIC)}))
    alpha = fl.PlotPanel(title="arbitration", config=fl.PlotConfig(paths=[
        fl.PlotSeries(value=_field(f), label=f) for f in ("alpha", "conf_in", "conf_au")],
        min_y_value=0.0, max_y_value=1.0, show_legend=True))
    tip = fl.PlotPanel(title="tip position (m)", config=fl.PlotConfig(paths=[
        fl.PlotSeries(value=_field(f"tip.{c}"), label=f"tip {c}") for c in "xyz"],
        show_legend=True))
    events = fl.RawMessagesPanel(title="approach events",
                                 config=fl.RawMessagesConfig(topic_path=APPROACH_TOPIC))
    side = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(content=alpha), fl.SplitItem(content=tip), fl.SplitItem(content=events)])
    layout = fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=three_d), fl.SplitItem(proportion=1, content=side)]))
    return layout.to_json() + "\n"


def shipped_layout() -> str:
    """The layout file as shipped inside the package."""
    return resources.files("sbc_cli.logs").joinpath(LAYOUT_FILE).read_text(encoding="utf-8")
