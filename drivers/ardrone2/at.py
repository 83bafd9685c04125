"""AT commands of the AR.Drone 2.0 (SDK 2.0), both ways: encode for the driver, parse for the simulator.

One place for every fact about the wire format of UDP port 5556: command
names, the float-as-int32 encoding, REF bits, sequence rules, the 1024-byte
datagram limit and the sign conversion between helideck's FLU-normalised
commands and the SDK's PCMD arguments.
"""

from __future__ import annotations

import math
import numbers
import re
import struct
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Final, TypeAlias

from drivers.ardrone2.errors import AtArgumentError

# --- REF bits (SDK ardrone_ref: bits 18, 20, 22, 24, 28 are always set) ---
REF_BASE: Final = 0x11540000  # land / "no flight" with the mandatory bits
REF_TAKEOFF: Final = 0x200  # bit 9
REF_EMERGENCY: Final = 0x100  # bit 8: toggles the emergency state

PCMD_FLAG_HOVER: Final = 0  # ignore the arguments, hold position
PCMD_FLAG_PROGRESSIVE: Final = 1  # use the arguments
PCMD_FLAG_COMBINED_YAW: Final = 2
PCMD_FLAG_ABSOLUTE: Final = 4  # PCMD_MAG: absolute (magnetometer) control

CTRL_MODE_NO_CONTROL: Final = 0
CTRL_MODE_GET_CONFIG: Final = 4  # the drone then sends its configuration on TCP 5559
CTRL_MODE_ACK: Final = 5  # acknowledge a config (clears the command-ack state bit)

MAX_DATAGRAM: Final = 1024  # the drone reads at most this many bytes per datagram
FIRST_SEQUENCE: Final = 1
WATCHDOG_TIMEOUT_S: Final = 2.0  # without commands for this long the drone hovers and flags com-watchdog

_INT32 = struct.Struct("<i")
_FLOAT = struct.Struct("<f")


def float_to_int32(value: float) -> int:
    """The signed 32-bit integer with the same bit pattern as ``value`` as an IEEE float32 (SDK rule)."""
    return _INT32.unpack(_FLOAT.pack(value))[0]


def int32_to_float(value: int) -> float:
    """Inverse of :func:`float_to_int32`; ``value`` must fit a signed 32-bit integer."""
    return _FLOAT.unpack(_INT32.pack(value))[0]


def pcmd_from_flu(roll: float, pitch: float, gaz: float, yaw: float) -> tuple[float, float, float, float]:
    """helideck's FLU-normalised set-point → the SDK's PCMD arguments.

    FLU: +roll lowers the right side (moves right), +pitch lowers the nose
    (moves forward), +gaz climbs, +yaw turns counter-clockwise seen from above.
    SDK PCMD: +roll tilts right, *negative* pitch lowers the nose, +gaz climbs,
    *positive* yaw spins clockwise. So pitch and yaw flip sign.
    """
    return roll, -pitch, gaz, -yaw


def flu_from_pcmd(roll: float, pitch: float, gaz: float, yaw: float) -> tuple[float, float, float, float]:
    """Inverse of :func:`pcmd_from_flu` (the simulator reads commands with it)."""
    return roll, -pitch, gaz, -yaw


def check_unit_range(name: str, value: float) -> float:
    """Reject non-finite or out-of-[-1, 1] command values by name instead of clipping silently."""
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        raise AtArgumentError(f"{name} must be a number in [-1, 1], got {value!r}")
    if not math.isfinite(value) or not -1.0 <= value <= 1.0:
        raise AtArgumentError(f"{name} must be in [-1, 1], got {value!r}")
    return float(value)


def _quote(name: str, text: str) -> str:
    if any(ch in text for ch in '"\r\n'):
        raise AtArgumentError(f"{name} must not contain quotes or line breaks: {text!r}")
    return f'"{text}"'


class AtEncoder:
    """Builds AT command strings with a strictly increasing sequence number (the drone drops older ones).

    Each method consumes one sequence number and returns the ASCII bytes of
    one command ending in ``\\r``; :func:`batch` packs them into datagrams.
    """

    def __init__(self, first_sequence: int = FIRST_SEQUENCE) -> None:
        if first_sequence < 1:
            raise AtArgumentError(f"first sequence number must be ≥ 1, got {first_sequence}")
        self._next = first_sequence

    @property
    def next_sequence(self) -> int:
        return self._next

    def _command(self, name: str, *arguments: str) -> bytes:
        sequence = self._next
        self._next += 1
        tail = "".join("," + argument for argument in arguments)
        return f"AT*{name}={sequence}{tail}\r".encode("ascii")

    def ref(self, takeoff: bool = False, emergency: bool = False) -> bytes:
        bits = REF_BASE | (REF_TAKEOFF if takeoff else 0) | (REF_EMERGENCY if emergency else 0)
        return self._command("REF", str(bits))

    def pcmd(self, roll: float, pitch: float, gaz: float, yaw: float, *, hover: bool = False) -> bytes:
        """PCMD in the SDK's own signs (use :func:`pcmd_from_flu` first); hover sends flag 0 and zeros."""
        values = [check_unit_range(n, v) for n, v in zip(("roll", "pitch", "gaz", "yaw"), (roll, pitch, gaz, yaw))]
        if hover:
            return self._command("PCMD", str(PCMD_FLAG_HOVER), "0", "0", "0", "0")
        return self._command("PCMD", str(PCMD_FLAG_PROGRESSIVE), *(str(float_to_int32(v)) for v in values))

    def pcmd_mag(
        self, roll: float, pitch: float, gaz: float, yaw: float, psi: float, psi_accuracy: float, *, hover: bool = False
    ) -> bytes:
        """PCMD_MAG: PCMD plus the magnetometer heading ``psi`` and its accuracy (both normalised to [-1, 1])."""
        names = ("roll", "pitch", "gaz", "yaw", "psi", "psi_accuracy")
        values = [check_unit_range(n, v) for n, v in zip(names, (roll, pitch, gaz, yaw, psi, psi_accuracy))]
        flag = PCMD_FLAG_HOVER if hover else PCMD_FLAG_PROGRESSIVE
        if hover:
            values = [0.0] * 6
        return self._command("PCMD_MAG", str(flag), *(str(float_to_int32(v)) for v in values))

    def ftrim(self) -> bytes:
        return self._command("FTRIM")

    def calib(self, device: int = 0) -> bytes:
        return self._command("CALIB", str(int(device)))

    def config(self, key: str, value: str) -> bytes:
        return self._command("CONFIG", _quote("config key", key), _quote("config value", value))

    def config_ids(self, session: str, user: str, application: str) -> bytes:
        return self._command("CONFIG_IDS", _quote("session id", session), _quote("user id", user), _quote("application id", application))

    def ctrl(self, mode: int, argument: int = 0) -> bytes:
        return self._command("CTRL", str(int(mode)), str(int(argument)))

    def comwdg(self) -> bytes:
        return self._command("COMWDG")


def batch(commands: Iterable[bytes], limit: int = MAX_DATAGRAM) -> list[bytes]:
    """Pack whole commands, in order, into as few datagrams of ≤ ``limit`` bytes as possible."""
    datagrams: list[bytes] = []
    current = bytearray()
    for command in commands:
        if len(command) > limit:
            raise AtArgumentError(f"AT command of {len(command)} bytes exceeds the {limit}-byte datagram limit")
        if len(current) + len(command) > limit:
            datagrams.append(bytes(current))
            current = bytearray()
        current += command
    if current:
        datagrams.append(bytes(current))
    return datagrams


# --- parsing, as the drone does it (used by the simulator and the tests) ---


@dataclass(frozen=True, slots=True)
class Ref:
    sequence: int
    bits: int

    @property
    def takeoff(self) -> bool:
        return bool(self.bits & REF_TAKEOFF)

    @property
    def emergency(self) -> bool:
        return bool(self.bits & REF_EMERGENCY)


@dataclass(frozen=True, slots=True)
class Pcmd:
    """Values in the SDK's signs; :func:`flu_from_pcmd` turns them into helideck's."""

    sequence: int
    flag: int
    roll: float
    pitch: float
    gaz: float
    yaw: float

    @property
    def hover(self) -> bool:
        return not self.flag & PCMD_FLAG_PROGRESSIVE


@dataclass(frozen=True, slots=True)
class PcmdMag:
    sequence: int
    flag: int
    roll: float
    pitch: float
    gaz: float
    yaw: float
    psi: float
    psi_accuracy: float

    @property
    def hover(self) -> bool:
        return not self.flag & PCMD_FLAG_PROGRESSIVE


@dataclass(frozen=True, slots=True)
class Ftrim:
    sequence: int


@dataclass(frozen=True, slots=True)
class Calib:
    sequence: int
    device: int


@dataclass(frozen=True, slots=True)
class Config:
    sequence: int
    key: str
    value: str


@dataclass(frozen=True, slots=True)
class ConfigIds:
    sequence: int
    session: str
    user: str
    application: str


@dataclass(frozen=True, slots=True)
class Ctrl:
    sequence: int
    mode: int
    argument: int


@dataclass(frozen=True, slots=True)
class Comwdg:
    sequence: int


@dataclass(frozen=True, slots=True)
class BadAtCommand:
    """A command the drone would ignore; kept in the result so it is reported, never raised."""

    text: str
    reason: str


AtCommand: TypeAlias = Ref | Pcmd | PcmdMag | Ftrim | Calib | Config | ConfigIds | Ctrl | Comwdg | BadAtCommand

_COMMAND = re.compile(r"^AT\*([A-Z_]+)=(.*)$", re.DOTALL)
_ARGUMENT = re.compile(r'"([^"]*)"|(-?\d+)')
# name → (number of arguments after the sequence, kinds: i = int, f = float-as-int32, s = quoted string)
_SIGNATURES: Final[dict[str, str]] = {
    "REF": "i",
    "PCMD": "iffff",
    "PCMD_MAG": "iffffff",
    "FTRIM": "",
    "CALIB": "i",
    "CONFIG": "ss",
    "CONFIG_IDS": "sss",
    "CTRL": "ii",
    "COMWDG": "",
}
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1


def _split_arguments(text: str) -> list[str | int] | None:
    """Split ``1,"a,b",-3`` into [1, "a,b", -3]; None when anything does not tokenise exactly."""
    values: list[str | int] = []
    position = 0
    while position <= len(text):
        match = _ARGUMENT.match(text, position)
        if match is None:
            return None
        values.append(match.group(1) if match.group(1) is not None else int(match.group(2)))
        position = match.end()
        if position == len(text):
            return values
        if text[position] != ",":
            return None
        position += 1
    return None


def parse_at_command(text: str) -> AtCommand:
    """Parse one command without its trailing ``\\r``; anything malformed becomes :class:`BadAtCommand`."""
    match = _COMMAND.match(text)
    if match is None:
        return BadAtCommand(text, "not of the form AT*NAME=<seq>,...")
    name, rest = match.groups()
    signature = _SIGNATURES.get(name)
    if signature is None:
        return BadAtCommand(text, f"unknown command {name}")
    arguments = _split_arguments(rest)
    if arguments is None:
        return BadAtCommand(text, "malformed arguments")
    if len(arguments) != 1 + len(signature):
        return BadAtCommand(text, f"{name} takes {1 + len(signature)} arguments, got {len(arguments)}")
    sequence, *values = arguments
    if not isinstance(sequence, int) or not 1 <= sequence <= _INT32_MAX:
        return BadAtCommand(text, "sequence number must be a positive integer")
    decoded: list[int | float | str] = []
    for kind, value in zip(signature, values):
        if kind == "s":
            if not isinstance(value, str):
                return BadAtCommand(text, "expected a quoted string")
            decoded.append(value)
            continue
        if not isinstance(value, int) or not _INT32_MIN <= value <= _INT32_MAX:
            return BadAtCommand(text, "expected a 32-bit integer")
        if kind == "f":
            number = int32_to_float(value)
            if not math.isfinite(number) or not -1.0 <= number <= 1.0:
                return BadAtCommand(text, f"float argument {number!r} outside [-1, 1]")
            decoded.append(number)
        else:
            decoded.append(value)
    builders = {
        "REF": Ref, "PCMD": Pcmd, "PCMD_MAG": PcmdMag, "FTRIM": Ftrim, "CALIB": Calib,
        "CONFIG": Config, "CONFIG_IDS": ConfigIds, "CTRL": Ctrl, "COMWDG": Comwdg,
    }
    return builders[name](sequence, *decoded)  # type: ignore[arg-type]


def parse_at_datagram(datagram: bytes) -> list[AtCommand]:
    """Split a datagram on ``\\r`` and parse each command; never raises, bad pieces are :class:`BadAtCommand`."""
    if len(datagram) > MAX_DATAGRAM:
        return [BadAtCommand(datagram[:40].decode("ascii", "replace"), f"datagram of {len(datagram)} bytes exceeds {MAX_DATAGRAM}")]
    try:
        text = datagram.decode("ascii")
    except UnicodeDecodeError:
        return [BadAtCommand(datagram[:40].decode("ascii", "replace"), "not ASCII")]
    pieces = text.split("\r")
    commands: list[AtCommand] = []
    for index, piece in enumerate(pieces):
        if index == len(pieces) - 1:
            if piece:
                commands.append(BadAtCommand(piece, "command not terminated by \\r"))
            break
        commands.append(parse_at_command(piece))
    return commands


def sequence_of(command: AtCommand) -> int | None:
    """The sequence number of a well-formed command (None for :class:`BadAtCommand`)."""
    return None if isinstance(command, BadAtCommand) else command.sequence
