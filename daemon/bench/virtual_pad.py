"""A virtual PS4-shaped joystick made by SDL itself (SDL ≥ 2.0.14), for driving real pygame code.

pygame 2.6 does not wrap ``SDL_JoystickAttachVirtual``, so it is reached
with ctypes in the very SDL library pygame loaded: SDL then emits the same
JOYDEVICEADDED / JOYAXISMOTION / JOYBUTTONDOWN events a USB pad would.
"""

from __future__ import annotations

import ctypes
import glob
import os

import pygame

SDL_JOYSTICK_TYPE_GAMECONTROLLER = 1
AXES, BUTTONS, HATS = 6, 16, 0


def _sdl() -> ctypes.CDLL | None:
    libs = glob.glob(os.path.join(os.path.dirname(pygame.__file__), "..", "pygame.libs", "libSDL2-2*"))
    candidates = libs or ["libSDL2-2.0.so.0"]
    for path in candidates:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        if hasattr(lib, "SDL_JoystickAttachVirtual"):
            lib.SDL_JoystickOpen.restype = ctypes.c_void_p
            lib.SDL_JoystickSetVirtualAxis.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int16]
            lib.SDL_JoystickSetVirtualButton.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint8]
            lib.SDL_JoystickClose.argtypes = [ctypes.c_void_p]
            return lib
    return None


SDL = _sdl()


class VirtualPad:
    """Plug in on construction; ``axis``/``button`` change its state; ``unplug`` removes it."""

    def __init__(self) -> None:
        if SDL is None:
            raise RuntimeError("this SDL has no virtual joysticks")
        self.index = SDL.SDL_JoystickAttachVirtual(SDL_JOYSTICK_TYPE_GAMECONTROLLER, AXES, BUTTONS, HATS)
        if self.index < 0:
            raise RuntimeError("SDL_JoystickAttachVirtual failed")
        self._handle = ctypes.c_void_p(SDL.SDL_JoystickOpen(self.index))

    def axis(self, axis: int, value: float) -> None:
        SDL.SDL_JoystickSetVirtualAxis(self._handle, axis, int(max(-1.0, min(1.0, value)) * 32767))
        SDL.SDL_JoystickUpdate()

    def button(self, button: int, pressed: bool) -> None:
        SDL.SDL_JoystickSetVirtualButton(self._handle, button, 1 if pressed else 0)
        SDL.SDL_JoystickUpdate()

    def press(self, button: int) -> None:
        self.button(button, True)
        self.button(button, False)

    def unplug(self) -> None:
        SDL.SDL_JoystickClose(self._handle)
        SDL.SDL_JoystickDetachVirtual(self.index)
