"""A bridge file: which opensourceleg actuator drives each of the exo's four joints, and how it is
mounted. TOML, one table per joint (names of :data:`exo_hri_bench.joints.JOINTS`)::

    rate_hz = 200                       # the controller's period (optional; 200 Hz)

    [joints.left_hip]
    class = "opensourceleg.actuators.tmotor:TMotorServoActuator"   # module:Class, an ActuatorBase
    gear_ratio = 9.0                    # motor radians per joint radian
    current_unit = "A"                  # what the class's motor_current reports: "A" or "mA"
    direction = 1                       # +1, or −1 where the actuator turns against flexion
    zero_rad = 0.0                      # the actuator's output angle (rad) at joint angle 0
    position_gains = [1.0, 0.0, 0.0, 0.0]   # optional: set_position_gains(kp, ki, kd, ff), SDK units
    port = "/dev/ttyACM0"               # optional: passed as the class's ``port``
    [joints.left_hip.options]           # optional: further keyword arguments of the class
    motor_type = "AK80-9"
    motor_id = 1

Joint angle q = direction · (output_position − zero_rad); joint torque τ = direction · motor_current
· (1e-3 if mA) · NM_PER_AMP · gear_ratio, with the class's own motor constants. Every field is
checked on load; a wrong one is named with its joint, and nothing is built.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import math
import os
from pathlib import Path
from typing import Any

import tomllib

from exo_hri_bench.joints import JOINTS
from exo_hri_bench.validation import ConfigError

CURRENT_UNITS = {"A": 1.0, "mA": 1e-3}
#: The example bridge file shipped with the package (four T-Motor AK80-9 through CAN); ``load_bridge("example")``.
EXAMPLE_BRIDGE = Path(__file__).with_name("example_bridge.toml")
_MAX_FILE_BYTES = 64 * 1024
_JOINT_KEYS = {"class", "gear_ratio", "current_unit", "direction", "zero_rad", "position_gains", "port", "options"}
#: Keyword arguments the bridge itself passes (or decides): not allowed under ``options``.
_RESERVED = {"tag", "gear_ratio", "offline", "port", "motor_constants"}


@dataclasses.dataclass(frozen=True)
class JointSpec:
    """One joint's actuator: the SDK class, its mounting and its keyword arguments."""

    joint: str
    cls: str
    gear_ratio: float
    current_unit: str
    direction: int
    zero_rad: float
    position_gains: tuple[float, float, float, float] | None = None
    port: str | None = None
    options: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def amps_per_unit(self) -> float:
        """Amperes per unit of the class's ``motor_current``."""
        return CURRENT_UNITS[self.current_unit]


@dataclasses.dataclass(frozen=True)
class BridgeSpec:
    """The four joints (order :data:`~exo_hri_bench.joints.JOINTS`) and the controller's rate."""

    joints: tuple[JointSpec, ...]
    rate_hz: float = 200.0
    source: str = "<memory>"

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz


def _number(where: str, value, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{where} must be a finite number (got {value!r})")
    if positive and value <= 0:
        raise ConfigError(f"{where} must be positive (got {value!r})")
    return float(value)


def _joint(name: str, table) -> JointSpec:
    where = f"joints.{name}"
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table")
    unknown = set(table) - _JOINT_KEYS
    if unknown:
        raise ConfigError(f"{where}: unknown keys {sorted(unknown)}; known: {sorted(_JOINT_KEYS)}")
    for key in ("class", "gear_ratio", "current_unit", "direction", "zero_rad"):
        if key not in table:
            raise ConfigError(f"{where}.{key} is missing")
    cls = table["class"]
    if not (isinstance(cls, str) and cls.count(":") == 1 and all(p.strip() for p in cls.split(":"))):
        raise ConfigError(f"{where}.class must be 'module:Class' (got {cls!r})")
    unit = table["current_unit"]
    if unit not in CURRENT_UNITS:
        raise ConfigError(f"{where}.current_unit must be one of {sorted(CURRENT_UNITS)} (got {unit!r})")
    direction = table["direction"]
    if isinstance(direction, bool) or direction not in (1, -1):
        raise ConfigError(f"{where}.direction must be 1 or -1 (got {direction!r})")
    zero = _number(f"{where}.zero_rad", table["zero_rad"])
    if abs(zero) > 2 * math.pi:
        raise ConfigError(f"{where}.zero_rad must lie within ±2π rad (got {zero!r})")
    gains = table.get("position_gains")
    if gains is not None:
        if not (isinstance(gains, list) and len(gains) == 4):
            raise ConfigError(f"{where}.position_gains must be [kp, ki, kd, ff] (got {gains!r})")
        gains = tuple(_number(f"{where}.position_gains[{i}]", g) for i, g in enumerate(gains))
        if min(gains) < 0:
            raise ConfigError(f"{where}.position_gains must not be negative (got {list(gains)})")
    port = table.get("port")
    if port is not None and not (isinstance(port, str) and port):
        raise ConfigError(f"{where}.port must be a non-empty string (got {port!r})")
    options = table.get("options", {})
    if not isinstance(options, dict):
        raise ConfigError(f"{where}.options must be a table")
    reserved = set(options) & _RESERVED
    if reserved:
        raise ConfigError(f"{where}.options may not set {sorted(reserved)}: the bridge file's own fields do")
    for key, value in options.items():
        if not isinstance(value, str | int | float | bool):
            raise ConfigError(f"{where}.options.{key} must be a string, number or boolean (got {value!r})")
    return JointSpec(name, cls.strip(), _number(f"{where}.gear_ratio", table["gear_ratio"], positive=True), unit,
                     int(direction), zero, gains, port, dict(options))


def parse_bridge(data: dict, source: str = "<memory>") -> BridgeSpec:
    """A :class:`BridgeSpec` from the bridge file's parsed TOML (raises :class:`ConfigError`)."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a bridge file is a TOML table")
    unknown = set(data) - {"rate_hz", "joints"}
    if unknown:
        raise ConfigError(f"{source}: unknown keys {sorted(unknown)}; known: ['joints', 'rate_hz']")
    rate = _number(f"{source}: rate_hz", data.get("rate_hz", 200.0), positive=True)
    if not 10.0 <= rate <= 2000.0:
        raise ConfigError(f"{source}: rate_hz must lie in [10, 2000] Hz (got {rate:g})")
    joints = data.get("joints")
    if not isinstance(joints, dict):
        raise ConfigError(f"{source}: a [joints.<name>] table per joint is required ({', '.join(JOINTS)})")
    missing, extra = [j for j in JOINTS if j not in joints], sorted(set(joints) - set(JOINTS))
    if missing or extra:
        raise ConfigError(f"{source}: the joints must be exactly {list(JOINTS)}"
                          + (f"; missing {missing}" if missing else "") + (f"; unknown {extra}" if extra else ""))
    try:
        return BridgeSpec(tuple(_joint(j, joints[j]) for j in JOINTS), rate, source)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def load_bridge(path: str | Path) -> BridgeSpec:
    """Read and check a bridge file (raises :class:`ConfigError` naming what is wrong); ``"example"``
    is :data:`EXAMPLE_BRIDGE`."""
    p = EXAMPLE_BRIDGE if str(path) == "example" else Path(path)
    try:
        size = p.stat().st_size
        if size > _MAX_FILE_BYTES:
            raise ConfigError(f"{p}: {size} bytes is not a bridge file (at most {_MAX_FILE_BYTES})")
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read the bridge file ({exc.strerror or exc})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: not valid TOML ({exc})") from None
    return parse_bridge(data, "example (exo_hri_bench/hardware/example_bridge.toml)" if p == EXAMPLE_BRIDGE else str(p))


def actuator_class(joint: JointSpec):
    """The SDK class ``joint`` names, imported; an opensourceleg ``ActuatorBase`` subclass."""
    from opensourceleg.actuators.base import ActuatorBase

    module, name = joint.cls.split(":")
    try:
        cls = getattr(importlib.import_module(module), name)
    except ImportError as exc:
        raise ConfigError(f"joints.{joint.joint}: cannot import {module} ({exc}); its vendor library may be "
                          "missing (opensourceleg's extras: dephy, moteus; python-can for T-Motor)") from None
    except AttributeError:
        raise ConfigError(f"joints.{joint.joint}: {module} has no {name}") from None
    if not (isinstance(cls, type) and issubclass(cls, ActuatorBase)):
        raise ConfigError(f"joints.{joint.joint}: {joint.cls} is not an opensourceleg ActuatorBase")
    return cls


def actuator_kwargs(joint: JointSpec, cls) -> dict[str, Any]:
    """The keyword arguments the bridge passes ``cls`` for ``joint`` (checked against its signature)."""
    kwargs = {"tag": joint.joint, "gear_ratio": joint.gear_ratio, **joint.options}
    if joint.port is not None:
        kwargs["port"] = joint.port
    params = inspect.signature(cls.__init__).parameters
    if not any(p.kind is p.VAR_KEYWORD for p in params.values()):
        unknown = sorted(set(kwargs) - set(params))
        if unknown:
            raise ConfigError(f"joints.{joint.joint}: {joint.cls} takes no {unknown}")
    return kwargs


def sdk_log_dir() -> Path:
    """Where the SDK's logger writes its files: ``$XDG_STATE_HOME/exo-hri-bench/opensourceleg``, else
    ``~/.local/state/exo-hri-bench/opensourceleg`` (opensourceleg's default is the working folder)."""
    base = os.environ.get("XDG_STATE_HOME")
    if not base or not os.path.isabs(base):
        base = str(Path.home() / ".local" / "state")
    return Path(base) / "exo-hri-bench" / "opensourceleg"


def route_sdk_log(folder: str | Path | None = None) -> Path:
    """Point opensourceleg's logger at ``folder`` (:func:`sdk_log_dir` by default), its file at INFO,
    before it opens a file; a logger that already opened one (a lab's own set-up) is left as it is.
    At the SDK's default file level (DEBUG) its offline mode writes a line per stubbed call — eight
    per period here, megabytes a minute — so the level is raised. Returns the folder."""
    from opensourceleg.logging.logger import LOGGER, Logger, LogLevel

    path = Path(folder) if folder is not None else sdk_log_dir()
    if not hasattr(LOGGER, "_file_handler"):  # the SDK opens its file at its first message
        path.mkdir(parents=True, exist_ok=True)
        Logger(log_path=str(path), file_level=LogLevel.INFO)
    return path


def build_actuators(spec: BridgeSpec, *, offline: bool = False) -> dict[str, Any]:
    """The SDK actuator objects ``spec`` names, by joint, constructed (not started); ``offline``:
    the SDK's offline mode (no hardware: commands are dropped, readings are the SDK's defaults)."""
    route_sdk_log()
    classes = {j.joint: actuator_class(j) for j in spec.joints}
    kwargs = {j.joint: actuator_kwargs(j, classes[j.joint]) for j in spec.joints}
    out = {}
    for j in spec.joints:
        try:
            out[j.joint] = classes[j.joint](**kwargs[j.joint], offline=offline)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"joints.{j.joint}: {j.cls} refused its arguments ({exc})") from None
    return out
