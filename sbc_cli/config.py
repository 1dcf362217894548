"""The one typed configuration object of sbc, loaded from TOML.

Every default carries its source next to it: the paper, the MICO sheet
(docs/model.md §9), or "our choice" with the reason. `docs/calibration.md` is the
long form of the same record. This module owns parsing and validation only;
it must not import the simulator, the scene or any I/O beyond reading the
TOML file it is given.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from sbc_cli.errors import ConfigError
from sbc_cli.openfile import InputFileError, read_text

__all__ = [
    "Config",
    "ModelConfig",
    "HumanConfig",
    "TrialConfig",
    "SceneConfig",
    "EstimateConfig",
    "MetricsConfig",
    "StatsConfig",
    "InputsConfig",
    "EngineConfig",
    "ExperimentConfig",
    "PlausibilityConfig",
    "TeleopConfig",
    "ProtocolConfig",
    "load_config",
    "config_from_dict",
]


STUCK_RULES = ("stall", "progress")
"""`trial.stuck_rule` values: the tip stands still (default), or no progress (comparison)."""
WRONG_BOLTS = ("any", "nearest")
"""`trial.wrong_bolt` values: which other bolt the wrong-target period believes in."""
MODES = ("kinematic", "dynamic")
"""`trial.mode` values: IK then set joints (default), or PD-controlled physics."""
DEVICES = ("keyboard", "joystick", "spacemouse", "scripted")
"""`teleop.device` values: the live input devices, and the scripted dry run."""


@dataclass(frozen=True)
class ModelConfig:
    """Arbitration model constants (docs/model.md §1)."""

    # Range of shared control. From the paper's policy illustration (Fig. 15):
    # at its start, 200 mm from the target, the positive and bell-shaped
    # policies give alpha = 0 (conf_in(d) = 0 for d >= D) while the negative
    # one has nearly full authority (conf_au(d) > 0 needs d <= D): the start is
    # at the edge of shared control, d = D (docs/world.md).
    D: float = 0.20
    # Regulation constant of conf_in (CIIU7). An open choice (the paper gives no
    # value): E = D^2 / 0.8 gives a = 0.2 for sigma_n = 0 and a -> 1 as
    # sigma_n -> D, so a smaller sigma_n rises faster, as in the paper's Fig. 2.
    # It sets conf_in(0) = erf(1/a), the share the robot keeps at its target
    # (docs/calibration.md has its sensitivity).
    E: float = 0.05
    # Autonomy-confidence level at d = sigma_a (CAU12); the paper: 0.45.
    gamma: float = 0.45


@dataclass(frozen=True)
class HumanConfig:
    """Synthesized human input (SS1-SS2)."""

    # A' as a speed. Our choice: the illustration's 200 mm approach takes
    # 8.1-8.8 s in the paper, i.e. roughly 25 mm/s along a curved path.
    speed: float = 0.025
    # The paper: mu_theta = 20 deg, sigma_theta = 10 deg.
    mu_theta_deg: float = 20.0
    sigma_theta_deg: float = 10.0


@dataclass(frozen=True)
class TrialConfig:
    """The trial loop of docs/model.md §4."""

    # The paper: 20 Hz.
    rate_hz: float = 20.0
    # Our choice: 1 cm, the screwdriver tip must be on the bolt head.
    success_radius: float = 0.01
    # How an approach fails (docs/world.md, "The outcome rule", 2026-12-17).
    # "stall" (our reading of the paper's "stuck at the nominal target"): the
    # tip has stayed within stuck_radius of one point for stuck_window seconds
    # while the human pushes (|x_t| above metrics.zero_speed), and it stands
    # within stuck_nominal_radius of the robot's current nominal target.
    # "progress" is the earlier rule, kept only for comparison: the distance to
    # the true bolt has not improved by stuck_progress for stuck_window seconds.
    stuck_rule: str = "stall"
    # A few mm (the SPEC's "small distance"): 2 mm over the 2 s window is a
    # mean speed of 1 mm/s, the measures' zero speed; the human alone crosses
    # it in 0.08 s.
    stuck_radius: float = 0.002
    # "At the nominal target" read as the success rule's closeness: within the
    # success radius (1 cm) of the robot's target. 1 m (beyond
    # any distance in the workspace; the value must be finite): a stall anywhere.
    stuck_nominal_radius: float = 0.01
    # W = 2 s, fixed before the first sweep of the world, after the first wave's
    # results (docs/world.md; dated in docs/findings.md): the
    # paper's intent-L5 stalls at the wrong bolt need arrival by tau - W, and
    # the earliest arrival is 7.2 s (nearest wrong bolt 0.180 m at A'); 2 s is
    # still 25 times the 0.08 s the human needs to leave a stall ball
    # ("longer than necessary").
    stuck_window: float = 2.0
    # The "progress" rule's step (unused by "stall").
    stuck_progress: float = 0.002
    # Our choice: 60 s, five times the unassisted approach time.
    time_limit: float = 60.0
    # The paper: wrong-target period 0..10 s, six levels.
    intent_levels_s: tuple[float, ...] = (0.0, 2.0, 4.0, 6.0, 8.0, 10.0)
    # The paper: autonomy offset 0..10 cm, six levels.
    autonomy_levels_m: tuple[float, ...] = (0.0, 0.02, 0.04, 0.06, 0.08, 0.10)
    # The bolt believed during the wrong-target period: "any" other bolt,
    # uniformly (the paper: "the robot considered another bolt"), or one of the
    # "nearest" others (within 1 cm of the nearest distance; the paper's
    # Uncertainty Modeling: "mistake a close-by object"). A sensitivity choice.
    wrong_bolt: str = "any"
    # Our choice: kinematic (IK then set joints) is the default, dynamic uses
    # joint position control and stepSimulation.
    mode: str = "kinematic"
    # Physics substeps per control step in dynamic mode (240 Hz / 20 Hz).
    dynamic_substeps: int = 12

    def steps(self, seconds: float) -> int:
        """A duration as whole control steps, round(seconds * rate_hz): the stuck window,
        the time limit and every check that reads them count steps, never compare float
        times (docs/engine.md, "Windows in steps")."""
        return int(round(seconds * self.rate_hz))


@dataclass(frozen=True)
class SceneConfig:
    """Bolt layout and home pose (docs/model.md §4, §9)."""

    # Home pose, found by IK (docs/world.md): the screwdriver straight down,
    # the tip 0.19 m from the base axis at azimuth -40 deg and z = 0.25 m, on
    # the kinova-ros home's arm branch; it is about D from every bolt.
    home_q: tuple[float, ...] = (3.639589, 3.036526, 1.782195, 5.361562, 2.41626, -1.042393)
    # Our choice of layout (docs/world.md): two parallel rows of three bolts,
    # 8 cm apart along a row, rows 8 cm apart, the outer row (row 0) 4 cm
    # higher, centred 0.29 m from the base axis at azimuth -40 deg. Every point
    # within 10 cm of a bolt (the largest autonomy offset) lies in the MICO's
    # tool-down workspace, and the home tip is 0.180-0.207 m from the bolts.
    # The rows run at 50 degrees, along the tangent, so neither is along an
    # axis of the robot's or the camera's frame.
    bolt_center: tuple[float, float, float] = (0.2222, -0.1864, 0.08)
    row_yaw_deg: float = 50.0
    bolt_spacing: float = 0.08
    row_separation: float = 0.08
    row_heights: tuple[float, float] = (0.04, 0.0)
    # Screwdriver length beyond the end-effector frame (our choice: 12 cm, a
    # hand screwdriver's shaft and bit).
    tool_length: float = 0.12
    # Fastest turn of the tool's orientation target toward straight down,
    # rad/s. Unused with the default home (the tool is already down); it only
    # matters for a home_q that holds the tool tilted (the first wave's
    # kinova-ros home held it 87 deg from down and needed 0.2 rad/s).
    max_turn_rate: float = 0.2


@dataclass(frozen=True)
class EstimateConfig:
    """How the policies get sigma_n and sigma_a (docs/model.md §2)."""

    # "distance": sigma^2 is the mean squared distance between the robot's
    # target and the true target (the project's literal reading of the paper);
    # "per-axis": that mean divided by 3.
    reading: str = "distance"
    # Sets per level of the calibration run that measures the deviations.
    calibration_sets: int = 10
    # Offset added to the sweep seed for the calibration run's streams.
    calibration_seed_offset: int = 1_000_003


@dataclass(frozen=True)
class MetricsConfig:
    """Per-timestep measures, paper eqs. MHF1-MHF2."""

    # An input (x_t, y_t, m_t, m/s) at or below this speed is zero in MHF1-MHF2.
    # Our choice: 1 mm/s (4 % of A', 0.05 mm per 20 Hz step), so a stalled
    # command (a residual near 1e-7 m/s) scores F = -1 and a standstill F = 1,
    # as the paper's Discussion describes (docs/world.md).
    zero_speed: float = 0.001
    # v_cT (a displacement, m) at or below this is zero: the tip is at the true
    # target only within a micrometre (our choice).
    zero_distance: float = 1e-6


@dataclass(frozen=True)
class StatsConfig:
    """Significance thresholds (docs/model.md §6)."""

    # The paper: simulations p < 0.001 (solid dot) and p < 0.01 (circle).
    sim_thresholds: tuple[float, float] = (0.001, 0.01)
    # The paper: experiments p < 0.01 and p < 0.05.
    exp_thresholds: tuple[float, float] = (0.01, 0.05)
    # The paper hides completion-time boxes under this success rate.
    min_success_for_box: float = 0.20


@dataclass(frozen=True)
class EngineConfig:
    """How the trial loop moves the arms (docs/engine.md)."""

    # Inverse kinematics of the kinematic mode: "numpy" (batched damped least
    # squares on the URDF chain, the same iteration as PyBullet's solver, tips
    # within 0.1 mm of it, a test) or "pybullet" (one calculateInverseKinematics
    # call per arm and step, the reference). Our choice, measured
    # (docs/engine.md): numpy, less CPU per approach-step than pybullet in most
    # runs on this shared machine. The dynamic mode always steps PyBullet.
    kinematics: str = "numpy"


@dataclass(frozen=True)
class ExperimentConfig:
    """Experiment sessions and their questionnaires (the paper's Experiment Setup)."""

    # The paper: four conditions, intent 5 s / 10 s x autonomy 1 cm / 3 cm,
    # labelled LL, LH, HL, HH (intent first) and drawn in this order in
    # Figs. 11-14. condition_intent_s[k] and condition_autonomy_m[k] belong to
    # conditions[k]; a session that gives only intent_tau_s and
    # autonomy_offset_m gets the label of the matching pair.
    conditions: tuple[str, ...] = ("LL", "LH", "HL", "HH")
    condition_intent_s: tuple[float, ...] = (5.0, 5.0, 10.0, 10.0)
    condition_autonomy_m: tuple[float, ...] = (0.01, 0.03, 0.01, 0.03)
    # The paper: eight assessment statements after each trial, with a positive
    # and a negative portion; it does not list them. Our choice: statements
    # 1-4 are the positive ones, 5-8 the negative ones (set your own).
    statements: int = 8
    positive_statements: tuple[int, ...] = (1, 2, 3, 4)
    # Our choice: a five-point Likert agreement, 1 = strongly disagree,
    # 5 = strongly agree (the paper does not give its scale). Negative
    # statements are reverse-scored (likert_min + likert_max - agreement) so
    # that, as in the paper's Fig. 14, a higher portion score is better.
    likert_min: int = 1
    likert_max: int = 5
    # The experimenter's trial rules, an override of [trial] for experiment
    # sessions (synthetic or live). The paper: "the experimenter terminated the
    # approaching trial shortly after the end effector stuck", against the
    # simulation's window "set longer than necessary": our choice 1 s, half the
    # simulation's W. The time limit: our choice, 40 s (the paper gives none).
    stuck_window: float = 1.0
    time_limit: float = 40.0

    def validate(self) -> None:
        """Reject an inconsistent condition table or questionnaire scale; raises ConfigError."""
        n = len(self.conditions)
        if not n or len(set(self.conditions)) != n or not all(
                isinstance(c, str) and c for c in self.conditions):
            raise ConfigError("experiment.conditions must be distinct non-empty labels")
        if len(self.condition_intent_s) != n or len(self.condition_autonomy_m) != n:
            raise ConfigError("experiment.condition_intent_s and condition_autonomy_m need one "
                              f"value per condition ({n})")
        for name in ("stuck_window", "time_limit"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"experiment.{name} must be > 0, got {getattr(self, name)}")
        pos = self.positive_statements
        if not all(isinstance(k, int) and not isinstance(k, bool) for k in pos):
            raise ConfigError("experiment.positive_statements must be integers")
        if not self.statements >= 2:
            raise ConfigError(f"experiment.statements must be >= 2, got {self.statements}")
        if not pos or len(set(pos)) != len(pos) or len(pos) >= self.statements or \
                not all(1 <= k <= self.statements for k in pos):
            raise ConfigError("experiment.positive_statements must be distinct statement "
                              f"numbers in 1..{self.statements}, leaving at least one negative")
        if not self.likert_min < self.likert_max:
            raise ConfigError("experiment.likert_min must be below likert_max")


@dataclass(frozen=True)
class PlausibilityConfig:
    """Warnings for mapped logs whose units or frames look wrong (docs/mapping.md)."""

    # Our choice: the MICO reaches 0.72 m from its shoulder (docs/model.md §9), so a
    # tip or bolt more than 2 m from the base origin is not in metres.
    max_position_m: float = 2.0
    # Our choice: teleoperated hand motion and the MICO's tip stay well below
    # 2 m/s; a faster input is a unit error (mm/s read as m/s is x1000).
    max_speed_m_s: float = 2.0
    # Our choice: the paper's approaches move at about 25 mm/s; an input whose
    # 95th-percentile speed is below 0.5 mm/s is a unit error (m/s read as mm/s).
    min_speed_m_s: float = 0.0005
    # Our choice: every approach ends at the true target or stuck near the
    # nominal one (<= 3 cm off in the paper's experiment); a tip that never
    # comes within 5 cm of any target is in the wrong frame or units.
    near_target_m: float = 0.05
    # Our choice: where the human dominates (alpha <= 0.5, or every step when
    # alpha is not mapped) the tip moves roughly along the human input; a mean
    # cosine below 0.3 means the input's frame is wrong.
    min_direction_cos: float = 0.3
    # Our choice: there the tip's speed is within a factor 5 of the human
    # input's (teleoperation scaling belongs in the mapping's frame scale).
    max_speed_ratio: float = 5.0

    def validate(self) -> None:
        """Every range must be positive; raises ConfigError."""
        for name in ("max_position_m", "max_speed_m_s", "min_speed_m_s", "near_target_m"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"plausibility.{name} must be > 0")
        if not self.min_speed_m_s < self.max_speed_m_s:
            raise ConfigError("plausibility.min_speed_m_s must be below max_speed_m_s")
        if not -1.0 <= self.min_direction_cos <= 1.0:
            raise ConfigError("plausibility.min_direction_cos must be in [-1, 1]")
        if not self.max_speed_ratio > 1.0:
            raise ConfigError("plausibility.max_speed_ratio must be > 1")


@dataclass(frozen=True)
class InputsConfig:
    """What sbc accepts when it reads logs (docs/robustness.md)."""

    # Our choice: alpha may leave [0, 1] by this much (a recorder's float32
    # round-off is ~6e-8) before a step is refused as invalid.
    alpha_tol: float = 1e-6
    # Our choice: bounds that keep a damaged or hostile file from making the
    # reader allocate without limit; sbc's own logs are ~1 MB, a chunk ~1 MB.
    # Longest record of an MCAP file or a ROS 1 bag (bytes).
    max_record_bytes: int = 1 << 30
    # Largest uncompressed chunk of an MCAP file or a ROS 1 bag (bytes; mcap
    # writes 1 MiB, rosbag2 4 MiB, ROS 1's rosbag 768 KiB).
    max_chunk_bytes: int = 1 << 28
    # Most uncompressed chunk data in one file (bytes).
    max_file_bytes: int = 1 << 34
    # Largest metadata record, ROS 1 record header, bag metadata.yaml,
    # mapping, session table or config file (bytes; sbc's metadata record,
    # with the config, is ~10 kB; a rosbag2 metadata.yaml ~1 kB a topic).
    max_metadata_bytes: int = 1 << 24
    # -- bounds on other people's recordings (docs/robustness.md, "Hostile
    # recordings"); each is far beyond what a real recorder writes.
    # Largest single message or blob, after decompression (bytes; a raw
    # 4K camera image is 25 MB, a dense lidar sweep a few MB).
    max_message_bytes: int = 1 << 28
    # Most topics of a bag (connections of a ROS 1 bag, which has one per
    # topic and publisher); `rosbag record -a` on a full robot gives hundreds.
    max_topics: int = 10_000
    # Most storage files of one split bag (one a minute for a week is 10,080).
    max_parts: int = 20_000
    # Most YAML aliases in a metadata.yaml (rosbag2 writes none) and its
    # deepest nesting (rosbag2 writes 6 levels).
    max_yaml_aliases: int = 100
    max_yaml_depth: int = 64
    # Largest temporary file sbc writes to read a file-compressed bag part or
    # an SQLite3 bag with its write-ahead log (bytes; also never more than the
    # temporary folder's free space).
    max_temp_bytes: int = 1 << 34
    # Most control steps in one log (our choice: 2 million, 280 times a trial
    # of six approaches that all run into the 60 s time limit at 20 Hz; about
    # 0.5 GB while it is read).
    max_steps: int = 2_000_000

    def validate(self) -> None:
        """Every bound must be positive; raises ConfigError."""
        if not 0 <= self.alpha_tol < 1:
            raise ConfigError(f"inputs.alpha_tol must be in [0, 1), got {self.alpha_tol}")
        for name in ("max_record_bytes", "max_chunk_bytes", "max_file_bytes",
                     "max_metadata_bytes", "max_steps", "max_message_bytes", "max_topics",
                     "max_parts", "max_yaml_depth", "max_temp_bytes"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"inputs.{name} must be > 0")
        if self.max_yaml_aliases < 0:
            raise ConfigError("inputs.max_yaml_aliases must be >= 0")


@dataclass(frozen=True)
class TeleopConfig:
    """A live session's input device, its axis mapping and the view (docs/teleop.md)."""

    # keyboard, joystick (SDL through pygame-ce), spacemouse or scripted.
    device: str = "keyboard"
    # SDL device index of the joystick or gamepad (0 = the first one).
    joystick_index: int = 0
    # Device axes that move the tip along the camera's X (right) and Y (up).
    # Our choice: 0 and 1, the left stick of SDL gamepads and a SpaceMouse's x, y.
    axis_x: int = 0
    axis_y: int = 1
    # SDL sticks report "up" as negative, so Y is inverted by default.
    invert_x: bool = False
    invert_y: bool = True
    # Radial dead zone as a fraction of full deflection (our choice: 0.1,
    # larger than the rest noise of common gamepads); beyond it the input is
    # rescaled so it still reaches 1 at full deflection.
    dead_zone: float = 0.1
    # Full deflection moves the tip at speed_scale * human.speed (our choice:
    # 1, the speed of the paper's simulated human).
    speed_scale: float = 1.0
    # The paper leaves depth (along the camera's view axis) free. Our reading,
    # "follow": the depth part of the participant's command closes the gap to
    # the true bolt's depth at up to the full-deflection speed, on the
    # participant's behalf; "none": the command has no depth part.
    depth: str = "follow"
    # Live view window size in pixels and the seconds shown between approaches.
    view_width: int = 640
    view_height: int = 480
    pause_s: float = 1.0
    # Draw the robot's input y_t as an arrow too (x_t and m_t are always drawn).
    show_robot_input: bool = True
    # Foxglove WebSocket server for the live stream (localhost only).
    foxglove_port: int = 8765

    def validate(self) -> None:
        """Reject unusable device settings; raises ConfigError."""
        if self.device not in DEVICES:
            raise ConfigError("teleop.device must be keyboard, joystick, spacemouse or scripted, "
                              f"got {self.device!r}")
        if self.depth not in ("follow", "none"):
            raise ConfigError(f"teleop.depth must be 'follow' or 'none', got {self.depth!r}")
        if not 0 <= self.dead_zone < 1:
            raise ConfigError(f"teleop.dead_zone must be in [0, 1), got {self.dead_zone}")
        if not self.speed_scale > 0:
            raise ConfigError(f"teleop.speed_scale must be > 0, got {self.speed_scale}")
        if min(self.axis_x, self.axis_y, self.joystick_index) < 0 or self.axis_x == self.axis_y:
            raise ConfigError("teleop.axis_x and axis_y must be two different axis indices >= 0")
        for name in ("invert_x", "invert_y", "show_robot_input"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"teleop.{name} must be true or false")
        if min(self.view_width, self.view_height) < 64 or self.pause_s < 0:
            raise ConfigError("teleop.view_width/height must be >= 64 and pause_s >= 0")


@dataclass(frozen=True)
class ProtocolConfig:
    """What `sbc experiment` runs per participant (the paper's Experiment Setup)."""

    # The paper: one trial per policy per condition.
    policies: tuple[str, ...] = ("positive", "negative", "bell")
    # The paper: each trial approaches three of the six bolts.
    bolts_per_trial: int = 3
    # The paper has eight statements with a positive and a negative portion
    # but does not print them. Our wording; statements 1-4 are the positive
    # ones (experiment.positive_statements), 5-8 the negative ones.
    statement_texts: tuple[str, ...] = (
        "The robot helped me reach the bolt I wanted.",
        "The robot understood which bolt I was going for.",
        "The robot's help made the task easier.",
        "I felt in control of the screwdriver.",
        "The robot pulled me toward the wrong bolt.",
        "The robot's motion was hard to predict.",
        "I had to fight the robot to get where I wanted.",
        "The robot made the task slower.",
    )

    def validate(self) -> None:
        """Reject an empty or inconsistent protocol; raises ConfigError."""
        if not self.policies or len(set(self.policies)) != len(self.policies):
            raise ConfigError("protocol.policies must be distinct policy names")
        if not 1 <= self.bolts_per_trial <= 6:
            raise ConfigError(f"protocol.bolts_per_trial must be 1..6, got {self.bolts_per_trial}")
        if not self.statement_texts or not all(isinstance(t, str) and t.strip()
                                               for t in self.statement_texts):
            raise ConfigError("protocol.statement_texts must be non-empty strings")


@dataclass(frozen=True)
class Config:
    """Everything a sweep, the metrics and the report depend on."""

    model: ModelConfig = field(default_factory=ModelConfig)
    human: HumanConfig = field(default_factory=HumanConfig)
    trial: TrialConfig = field(default_factory=TrialConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    estimate: EstimateConfig = field(default_factory=EstimateConfig)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    stats: StatsConfig = field(default_factory=StatsConfig)
    engine: EngineConfig = field(default_factory=EngineConfig)
    experiment: ExperimentConfig = field(default_factory=ExperimentConfig)
    plausibility: PlausibilityConfig = field(default_factory=PlausibilityConfig)
    teleop: TeleopConfig = field(default_factory=TeleopConfig)
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)
    inputs: InputsConfig = field(default_factory=InputsConfig)

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (tuples become lists), suitable for JSON/TOML."""
        result: dict[str, Any] = json.loads(json.dumps(dataclasses.asdict(self)))
        return result

    def to_json(self) -> str:
        """Canonical JSON: sorted keys, no whitespace."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))

    def digest(self) -> str:
        """Short SHA-256 of the canonical JSON, used in captions and logs."""
        return hashlib.sha256(self.to_json().encode()).hexdigest()[:12]

    def validate(self) -> None:
        """Reject values the model cannot use; raises ConfigError."""
        m, t = self.model, self.trial
        if not m.D > 0:
            raise ConfigError(f"model.D must be > 0, got {m.D}")
        if not m.E > 0:
            raise ConfigError(f"model.E must be > 0, got {m.E}")
        if not 0 < m.gamma < 1:
            raise ConfigError(f"model.gamma must be in (0, 1), got {m.gamma}")
        if not t.rate_hz > 0:
            raise ConfigError(f"trial.rate_hz must be > 0, got {t.rate_hz}")
        if self.engine.kinematics not in ("numpy", "pybullet"):
            raise ConfigError(f"engine.kinematics must be 'numpy' or 'pybullet', "
                              f"got {self.engine.kinematics!r}")
        if t.mode not in MODES:
            raise ConfigError(f"trial.mode must be 'kinematic' or 'dynamic', got {t.mode!r}")
        if self.estimate.reading not in ("distance", "per-axis"):
            raise ConfigError(
                f"estimate.reading must be 'distance' or 'per-axis', got {self.estimate.reading!r}"
            )
        if not self.human.speed > 0:
            raise ConfigError(f"human.speed must be > 0, got {self.human.speed}")
        for name in ("success_radius", "stuck_window", "time_limit", "stuck_radius",
                     "stuck_nominal_radius", "stuck_progress"):
            if not getattr(t, name) > 0:
                raise ConfigError(f"trial.{name} must be > 0")
        for name in ("stuck_window", "time_limit"):
            if t.steps(getattr(t, name)) < 1:
                raise ConfigError(f"trial.{name} must be at least one control step "
                                  f"(1 / rate_hz = {1 / t.rate_hz:g} s)")
        if t.stuck_rule not in STUCK_RULES:
            raise ConfigError(f"trial.stuck_rule must be one of {', '.join(STUCK_RULES)}, "
                              f"got {t.stuck_rule!r}")
        if t.wrong_bolt not in WRONG_BOLTS:
            raise ConfigError(f"trial.wrong_bolt must be one of {', '.join(WRONG_BOLTS)}, "
                              f"got {t.wrong_bolt!r}")
        for name in ("zero_speed", "zero_distance"):
            if not getattr(self.metrics, name) >= 0:
                raise ConfigError(f"metrics.{name} must be >= 0, got {getattr(self.metrics, name)}")
        if not t.intent_levels_s or not t.autonomy_levels_m:
            raise ConfigError("trial.intent_levels_s and trial.autonomy_levels_m must be non-empty")
        for name in ("intent_levels_s", "autonomy_levels_m"):
            if not all(v >= 0 for v in getattr(t, name)):
                raise ConfigError(f"trial.{name} must be >= 0, got {list(getattr(t, name))}")
        if not self.estimate.calibration_sets >= 1:
            raise ConfigError("estimate.calibration_sets must be >= 1, got "
                              f"{self.estimate.calibration_sets}")
        self.inputs.validate()
        self.experiment.validate()
        self.plausibility.validate()
        self.teleop.validate()
        self.protocol.validate()

    def check_sigma_n(self, sigma_n: float) -> None:
        """CIIU7 needs E > (sigma_n - D)^2 so that a > 0; raises ConfigError."""
        bound = (sigma_n - self.model.D) ** 2
        if not bound < self.model.E:
            raise ConfigError(
                f"model.E = {self.model.E} must exceed (sigma_n - D)^2 = {bound:.6g} "
                f"for sigma_n = {sigma_n:.6g} m (CIIU7 would give a <= 0)"
            )

    def for_experiment(self) -> Config:
        """The same config with the experimenter's trial rules (`[experiment]`) in `trial`."""
        ex = self.experiment
        return dataclasses.replace(self, trial=dataclasses.replace(
            self.trial, stuck_window=ex.stuck_window, time_limit=ex.time_limit))

    @property
    def dt(self) -> float:
        """Control period in seconds."""
        return 1.0 / self.trial.rate_hz


_SECTIONS: dict[str, type] = {
    "model": ModelConfig,
    "human": HumanConfig,
    "trial": TrialConfig,
    "scene": SceneConfig,
    "estimate": EstimateConfig,
    "metrics": MetricsConfig,
    "stats": StatsConfig,
    "engine": EngineConfig,
    "experiment": ExperimentConfig,
    "plausibility": PlausibilityConfig,
    "teleop": TeleopConfig,
    "protocol": ProtocolConfig,
    "inputs": InputsConfig,
}


def _coerce(cls: type, name: str, values: dict[str, Any], where: str) -> Any:
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) in [{name}]: {', '.join(unknown)}")
    defaults = cls()
    kwargs: dict[str, Any] = {}
    for key, value in values.items():
        default = getattr(defaults, key)
        if isinstance(default, tuple):
            if not isinstance(value, (list, tuple)):
                raise ConfigError(f"{where}: [{name}].{key} must be a list")
            value = tuple(_item(v, default[0] if default else None, f"{where}: [{name}].{key}")
                          for v in value)
        elif isinstance(default, float):
            value = _number(value, f"{where}: [{name}].{key}")
        elif isinstance(default, int) and not isinstance(default, bool):
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"{where}: [{name}].{key} must be an integer")
        elif isinstance(default, str) and not isinstance(value, str):
            raise ConfigError(f"{where}: [{name}].{key} must be a string")
        kwargs[key] = value
    return cls(**kwargs)


def _number(value: Any, what: str) -> float:
    """A finite float from a TOML number; booleans, text and overflowing ints refused."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{what} must be a number, got {type(value).__name__}")
    try:
        out = float(value)
    except OverflowError:
        raise ConfigError(f"{what} is too large") from None
    if not math.isfinite(out):
        raise ConfigError(f"{what} must be finite")
    return out


def _item(value: Any, like: Any, what: str) -> Any:
    """One element of a list key, of the type of the default's elements."""
    if isinstance(like, float):
        return _number(value, f"{what} elements")
    if isinstance(like, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{what} elements must be true or false")
    elif isinstance(like, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{what} elements must be integers")
    elif isinstance(like, str) and not isinstance(value, str):
        raise ConfigError(f"{what} elements must be strings")
    return value


def config_from_dict(data: dict[str, Any], where: str = "config") -> Config:
    """Build and validate a Config from a nested dict (missing keys keep defaults)."""
    unknown = sorted(set(data) - set(_SECTIONS))
    if unknown:
        raise ConfigError(f"{where}: unknown section(s): {', '.join(unknown)}")
    parts = {}
    for name, cls in _SECTIONS.items():
        section = data.get(name, {})
        if not isinstance(section, dict):
            raise ConfigError(f"{where}: [{name}] must be a table")
        parts[name] = _coerce(cls, name, section, where)
    cfg = Config(**parts)
    try:
        cfg.validate()
    except ConfigError as e:
        raise ConfigError(f"{where}: {e}") from None
    return cfg


def load_config(path: str | Path | None) -> Config:
    """Load a TOML config file; None gives the validated defaults."""
    if path is None:
        cfg = Config()
        cfg.validate()
        return cfg
    p = Path(path)
    try:
        # a config cannot raise its own bound: the default's
        data = tomllib.loads(read_text(p, InputsConfig.max_metadata_bytes,
                                       "inputs.max_metadata_bytes", what="a TOML config"))
    except InputFileError as e:
        if e.problem == "no such file":
            raise ConfigError(f"{p}: no such config file") from None
        raise ConfigError(f"{p}: cannot read the config: {e.problem}") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{p}: not valid TOML: {e}") from None
    except RecursionError:
        raise ConfigError(f"{p}: nested too deeply to be a config") from None
    return config_from_dict(data, where=str(p))
