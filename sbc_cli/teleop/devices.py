"""Input devices of a live session behind one interface: keyboard, SDL joystick, SpaceMouse, script.

Every device answers `poll(obs)` with a `DeviceInput`: two axes in the unit
disk (camera X to the right, camera Y up) after the axis mapping, inversion
and radial dead zone of `[teleop]`, and whether the participant asked to
stop. `shape_axes` is the one place raw device values become those axes.
The keyboard and SDL joysticks come through pygame-ce (one `PygameEvents`
pump per step, shared with the live window), the SpaceMouse through
pyspacemouse, and `ScriptedDevice` steers toward the true bolt from the
observation, for tests and dry runs of the protocol. This module must not
know about policies, the scene or logs; pygame and pyspacemouse are
imported only when such a device is opened.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from sbc_cli.config import TeleopConfig
from sbc_cli.errors import SbcError

__all__ = [
    "DeviceError",
    "DeviceInput",
    "Observation",
    "Device",
    "PygameEvents",
    "KeyboardDevice",
    "JoystickDevice",
    "SpaceMouseDevice",
    "ScriptedDevice",
    "shape_axes",
    "open_device",
    "require_pygame",
]

Vec = NDArray[np.float64]


class DeviceError(SbcError):
    """A device that cannot be opened or read."""


@dataclass(frozen=True)
class DeviceInput:
    """One poll: the two camera-plane axes in the unit disk, and a stop request."""

    axes: tuple[float, float]
    quit: bool = False


@dataclass(frozen=True)
class Observation:
    """What a device may look at (only the scripted one does): the step's state."""

    t: float
    tip: Vec
    true: Vec
    camera_x: Vec  # unit vectors of the camera's X (right) and Y (up) axes in base
    camera_y: Vec


class Device(Protocol):
    """A human input device."""

    name: str

    def poll(self, obs: Observation) -> DeviceInput: ...

    def close(self) -> None: ...


def shape_axes(raw: Sequence[float], cfg: TeleopConfig) -> tuple[float, float]:
    """Raw device axes to camera-plane axes: mapping, inversion, radial dead zone, unit disk."""
    n = len(raw)
    if max(cfg.axis_x, cfg.axis_y) >= n:
        raise DeviceError(f"teleop.axis_x/axis_y = {cfg.axis_x}/{cfg.axis_y}, but the device "
                          f"has {n} axes (0..{n - 1})")
    ax = -float(raw[cfg.axis_x]) if cfg.invert_x else float(raw[cfg.axis_x])
    ay = -float(raw[cfg.axis_y]) if cfg.invert_y else float(raw[cfg.axis_y])
    r = math.hypot(ax, ay)
    if r <= cfg.dead_zone or r == 0.0:
        return 0.0, 0.0
    # Rescale so the output starts at 0 at the dead zone's edge and is 1 at full deflection.
    scale = min(1.0, (r - cfg.dead_zone) / (1.0 - cfg.dead_zone)) / r
    return ax * scale, ay * scale


def require_pygame() -> Any:
    """pygame-ce, or a one-line error naming the extra."""
    try:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
        import pygame
    except ImportError:
        raise DeviceError("live sessions need pygame-ce: pip install 'sbc[teleop]'") from None
    return pygame


class PygameEvents:
    """The one pygame event pump of a session: held keys and the quit request.

    The live window and the keyboard and joystick devices read from it; it
    is pumped once per control step by `pump()`.
    """

    def __init__(self, display: bool):
        self.pg = require_pygame()
        self.pg.display.init()
        self.pg.joystick.init()
        self.display = display
        self.held: set[int] = set()
        self.pressed: list[int] = []  # keys pressed since the last pump, in order
        self.quit = False

    def pump(self) -> None:
        pg = self.pg
        self.pressed = []
        for ev in pg.event.get():
            if ev.type == pg.QUIT:
                self.quit = True
            elif ev.type == pg.KEYDOWN:
                self.held.add(ev.key)
                self.pressed.append(ev.key)
                if ev.key == pg.K_ESCAPE:
                    self.quit = True
            elif ev.type == pg.KEYUP:
                self.held.discard(ev.key)

    def close(self) -> None:
        self.pg.joystick.quit()
        self.pg.display.quit()


class KeyboardDevice:
    """Arrow keys or WASD: each held key pushes its axis to full deflection; Esc stops.

    Keys come as window events, so the keyboard needs the live window (a
    real one, or SDL's dummy video driver in tests).
    """

    name = "keyboard"

    def __init__(self, events: PygameEvents, cfg: TeleopConfig):
        pg = events.pg
        self.events, self.cfg = events, cfg
        self._right = {pg.K_RIGHT, pg.K_d}
        self._left = {pg.K_LEFT, pg.K_a}
        self._up = {pg.K_UP, pg.K_w}
        self._down = {pg.K_DOWN, pg.K_s}

    def poll(self, obs: Observation) -> DeviceInput:
        held = self.events.held
        ax = float(bool(held & self._right)) - float(bool(held & self._left))
        ay = float(bool(held & self._up)) - float(bool(held & self._down))
        r = math.hypot(ax, ay)
        scale = 1.0 / r if r > 1.0 else 1.0  # diagonals are full deflection, not 1.41
        return DeviceInput((ax * scale, ay * scale), self.events.quit)

    def close(self) -> None:
        pass


class JoystickDevice:
    """A gamepad or joystick through SDL (pygame-ce); button 1 or Esc stops."""

    def __init__(self, events: PygameEvents, cfg: TeleopConfig):
        pg = events.pg
        count = pg.joystick.get_count()
        if cfg.joystick_index >= count:
            raise DeviceError(f"no joystick {cfg.joystick_index}: SDL sees {count} "
                              "(is it plugged in? set teleop.joystick_index)")
        self.events, self.cfg = events, cfg
        self.stick = pg.joystick.Joystick(cfg.joystick_index)
        self.name = f"sdl:{self.stick.get_name()}"

    def poll(self, obs: Observation) -> DeviceInput:
        raw = [self.stick.get_axis(i) for i in range(self.stick.get_numaxes())]
        stop = self.stick.get_numbuttons() > 1 and bool(self.stick.get_button(1))
        return DeviceInput(shape_axes(raw, self.cfg), self.events.quit or stop)

    def close(self) -> None:
        pass


class SpaceMouseDevice:
    """A 3Dconnexion SpaceMouse through pyspacemouse: its x and y push (z, the depth, unused)."""

    def __init__(self, cfg: TeleopConfig, events: PygameEvents | None = None):
        try:
            import pyspacemouse
        except ImportError:
            raise DeviceError("the SpaceMouse needs pyspacemouse: pip install 'sbc[teleop]'"
                              ) from None
        try:
            self.dev = pyspacemouse.open()
        except Exception as e:  # the library raises several kinds for a missing device
            raise DeviceError(f"cannot open a SpaceMouse: {e}") from None
        if not self.dev:
            raise DeviceError("no SpaceMouse found (is it plugged in, with hidapi access?)")
        self.cfg, self.events = cfg, events
        info = getattr(self.dev, "info", None) or getattr(self.dev, "name", "")
        self.name = f"spacemouse:{getattr(info, 'name', info) or 'SpaceMouse'}"

    def poll(self, obs: Observation) -> DeviceInput:
        state = self.dev.read()
        raw = [float(state.x), float(state.y), float(state.z)]
        buttons = list(getattr(state, "buttons", []) or [])
        stop = len(buttons) > 1 and bool(buttons[1])
        quit_ = stop or (self.events is not None and self.events.quit)
        return DeviceInput(shape_axes(raw, self.cfg), quit_)

    def close(self) -> None:
        close = getattr(self.dev, "close", None)
        if callable(close):
            close()


class ScriptedDevice:
    """A stand-in participant: full deflection toward the true bolt in the camera plane.

    It pushes along the true bolt's direction projected on the camera's X-Y
    plane, easing off within `ease` metres (like a person who slows down on
    the bolt). Used by the tests and for dry runs; never a result about
    people.
    """

    name = "scripted"

    def __init__(self, ease: float = 0.02, events: PygameEvents | None = None):
        self.ease = ease
        self.events = events

    def poll(self, obs: Observation) -> DeviceInput:
        v = obs.true - obs.tip
        px, py = float(v @ obs.camera_x), float(v @ obs.camera_y)
        r = math.hypot(px, py)
        quit_ = self.events is not None and self.events.quit
        if r == 0.0:
            return DeviceInput((0.0, 0.0), quit_)
        gain = min(1.0, r / self.ease) / r
        return DeviceInput((px * gain, py * gain), quit_)

    def close(self) -> None:
        pass


def open_device(cfg: TeleopConfig, events: PygameEvents | None) -> Device:
    """The device `cfg.device` names; keyboard and joystick need the pygame event pump."""
    if cfg.device == "scripted":
        return ScriptedDevice(events=events)
    if cfg.device == "spacemouse":
        return SpaceMouseDevice(cfg, events)
    if events is None:
        raise DeviceError(f"the {cfg.device} needs the live window's event loop")
    if cfg.device == "keyboard":
        if not events.display:
            raise DeviceError("the keyboard needs the live window (drop --no-view)")
        return KeyboardDevice(events, cfg)
    return JoystickDevice(events, cfg)
