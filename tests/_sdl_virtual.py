"""SDL's virtual joystick (SDL_JoystickAttachVirtual) on pygame-ce's own SDL library, for tests.

pygame-ce does not wrap the virtual-joystick API, so this calls it with
ctypes on the SDL shared library pygame-ce ships (the same instance pygame
uses, so pygame sees the stick as a real one).
"""

from __future__ import annotations

import ctypes
import glob
import os

SDL_JOYSTICK_TYPE_GAMECONTROLLER = 1


def _sdl():
    import pygame

    libs = os.path.join(os.path.dirname(pygame.__file__), os.pardir, "pygame_ce.libs")
    found = glob.glob(os.path.join(libs, "libSDL2-2*")) or glob.glob(
        os.path.join(os.path.dirname(pygame.__file__), "libSDL2*"))
    if not found:
        raise RuntimeError("pygame-ce's SDL library not found")
    sdl = ctypes.CDLL(found[0])
    sdl.SDL_JoystickAttachVirtual.argtypes = [ctypes.c_int] * 4
    sdl.SDL_JoystickDetachVirtual.argtypes = [ctypes.c_int]
    sdl.SDL_JoystickFromInstanceID.restype = ctypes.c_void_p
    sdl.SDL_JoystickFromInstanceID.argtypes = [ctypes.c_int]
    sdl.SDL_JoystickSetVirtualAxis.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int16]
    return sdl


class VirtualJoystick:
    """A virtual gamepad with `axes` axes and two buttons, attached to SDL."""

    def __init__(self, axes: int = 4):
        import pygame

        pygame.display.init()
        pygame.joystick.init()
        self.sdl = _sdl()
        self.index = self.sdl.SDL_JoystickAttachVirtual(SDL_JOYSTICK_TYPE_GAMECONTROLLER, axes,
                                                        2, 0)
        if self.index < 0:
            raise RuntimeError("SDL_JoystickAttachVirtual failed")
        pygame.event.pump()
        self.stick = pygame.joystick.Joystick(self.index)
        self.handle = self.sdl.SDL_JoystickFromInstanceID(self.stick.get_instance_id())

    def set_axes(self, values):
        """Set the axes (each in [-1, 1]) and let SDL publish them."""
        for i, v in enumerate(values):
            raw = int(max(-1.0, min(1.0, v)) * 32767)
            self.sdl.SDL_JoystickSetVirtualAxis(self.handle, i, raw)
        self.sdl.SDL_JoystickUpdate()

    def detach(self):
        self.sdl.SDL_JoystickDetachVirtual(self.index)
