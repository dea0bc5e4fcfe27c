"""Parameters as data: YAML files under `configs/`, loaded once into validated frozen dataclasses.

Every loader checks each key's presence, type and range and raises `ConfigError` naming the file,
the dotted key and what is allowed (docs/architecture.md). No gains live in code. Every loader
takes the file it reads: the bundled defaults (bundled.py) are resolved at the command lines only.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import yaml

from asmc_offboard.errors import ConfigError

INF = math.inf


class FileProblem(ConfigError):
    """A config or mission file that cannot be used as a whole (missing, binary, bad YAML): a
    ConfigError (key '<file>') whose message is one sentence naming the file, and for bad YAML
    the line and column, as compilers write them (``path:line:col: ...``)."""

    def __init__(self, path: str | Path, problem: str, where: str = "") -> None:
        super().__init__(str(path), "<file>", problem)
        self.args = (f"{path}{where}: {problem}",)


def _yaml_problem(path: Path, exc: yaml.YAMLError) -> FileProblem:
    mark = getattr(exc, "problem_mark", None)
    where = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
    what = ": ".join(str(p) for p in (getattr(exc, "context", None),
                                     getattr(exc, "problem", None)) if p) or type(exc).__name__
    return FileProblem(path, f"is not valid YAML: {what}", where)


def parse_yaml_file(path: str | Path) -> Any:
    """The one YAML file reader (configs and missions): the parsed document; a missing file,
    a binary file or bad syntax becomes a `FileProblem` naming the file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except IsADirectoryError:
        raise FileProblem(path, "is a folder, not a YAML file") from None
    except OSError as exc:
        raise FileProblem(path, f"cannot be read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise FileProblem(path, "is not UTF-8 text (configs and missions are YAML)") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise _yaml_problem(path, exc) from None


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Parse a YAML mapping (`parse_yaml_file`); anything but a mapping is a ConfigError."""
    data = parse_yaml_file(path)
    if not isinstance(data, dict):
        raise ConfigError(str(path), "<root>", "must be a mapping of keys to values")
    return data


# (dotted key, problem) -> the exception to raise; a Section's default is ConfigError(path, ...)
Failure = Callable[[str, str], Exception]


@dataclass(frozen=True)
class Bound:
    """An allowed range [lo, hi], or (lo, hi] with ``lo_open``; always of finite numbers."""

    lo: float = -INF
    hi: float = INF
    lo_open: bool = False

    def text(self) -> str:
        return _range(self.lo, self.hi, self.lo_open)


class Section:
    """A view on one mapping of a config file that validates what is read from it: the one
    validator of the YAML files (configs and missions). ``fail`` makes the exception for a bad
    value (default: ConfigError naming the file); mission files raise MissionError."""

    def __init__(self, data: Any, path: str | Path, prefix: str,
                 fail: Failure | None = None) -> None:
        self.path = str(path)
        self.prefix = prefix
        self.fail: Failure = fail or (lambda key, problem: ConfigError(self.path, key, problem))
        if not isinstance(data, dict):
            raise self.fail(prefix or "<root>", "must be a mapping")
        self.data = data

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def has(self, name: str) -> bool:
        return name in self.data

    def section(self, name: str) -> Section:
        if name not in self.data:
            raise self.fail(self.key(name), "is missing (a mapping is required)")
        return Section(self.data[name], self.path, self.key(name), self.fail)

    def within(self, name: str, bound: Bound, default: float | None = None) -> float:
        """`number` in ``bound``."""
        return self.number(name, bound.lo, bound.hi, default, bound.lo_open)

    def number(self, name: str, lo: float = -INF, hi: float = INF, default: float | None = None,
               lo_open: bool = False) -> float:
        """A finite real number in [lo, hi] (or (lo, hi] with lo_open): ±inf and NaN are
        refused whatever the bounds, open or not (one rule for every YAML file)."""
        allowed = _range(lo, hi, lo_open)
        if name not in self.data:
            if default is not None:
                return float(default)
            raise self.fail(self.key(name), f"is missing; allowed: {allowed}")
        value = self.data[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(self.key(name), f"must be a number, got {value!r}; allowed: {allowed}")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(self.key(name), f"= {value:g} is not a finite number; allowed: {allowed}")
        bad_lo = value <= lo if lo_open else value < lo
        if bad_lo or value > hi:
            raise self.fail(self.key(name), f"= {value:g} is out of range; allowed: {allowed}")
        return value

    def vector(self, name: str, n: int, lo: float = -INF, hi: float = INF,
               default: tuple[float, ...] | None = None) -> tuple[float, ...]:
        if name not in self.data and default is not None:
            return tuple(float(v) for v in default)
        value = self.data.get(name)
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.fail(self.key(name), f"must be a list of {n} numbers, got {value!r}")
        sub = Section({str(i): v for i, v in enumerate(value)}, self.path, self.key(name),
                      self.fail)
        return tuple(sub.number(str(i), lo, hi) for i in range(n))

    def boolean(self, name: str, default: bool | None = None) -> bool:
        if name not in self.data and default is not None:
            return default
        value = self.data.get(name)
        if not isinstance(value, bool):
            raise self.fail(self.key(name), f"must be true or false, got {value!r}")
        return value

    def choice(self, name: str, allowed: tuple[Any, ...], default: Any = None) -> Any:
        if name not in self.data and default is not None:
            return default
        value = self.data.get(name)
        if value not in allowed:
            options = ", ".join(repr(a) for a in allowed)
            raise self.fail(self.key(name), f"= {value!r} is not allowed; allowed: {options}")
        return value

    def text(self, name: str, default: str | None = None) -> str:
        value = self.data.get(name, default)
        if not isinstance(value, str):
            raise self.fail(self.key(name), f"must be a string, got {value!r}")
        return value

    def reject_unknown(self, known: set[str]) -> None:
        """Typos should fail loudly rather than silently fall back to a default."""
        for name in self.data:
            if name not in known:
                options = ", ".join(sorted(known))
                raise self.fail(self.key(str(name)), f"is not a known key; known keys: {options}")


def _range(lo: float, hi: float, lo_open: bool = False) -> str:
    left = "(" if lo_open else "["
    return f"{left}{lo:g}, {hi:g}]"


# --------------------------------------------------------------------------------------------
# Vehicle
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body and rotor parameters of Eq. 8-10 (SI units)."""

    mass_kg: float
    g_m_s2: float
    arm_m: float
    ixx_kg_m2: float
    iyy_kg_m2: float
    izz_kg_m2: float
    jr_kg_m2: float
    thrust_coeff: float          # b [N s^2]: rotor thrust = b * Omega^2
    drag_coeff: float            # d [N m s^2]: rotor drag torque = d * Omega^2
    omega_max_rad_s: float
    rotor_limits: bool
    name: str = "quadrotor"

    @property
    def hover_omega_rad_s(self) -> float:
        """Rotor speed at which four rotors carry the nominal weight."""
        return math.sqrt(self.mass_kg * self.g_m_s2 / (4.0 * self.thrust_coeff))


def load_vehicle(path: str | Path) -> VehicleParams:
    path = Path(path)
    sec = Section(read_yaml(path), path, "").section("vehicle")
    known = {f.name for f in fields(VehicleParams)}
    sec.reject_unknown(known)
    pos = dict(lo=0.0, lo_open=True)
    return VehicleParams(
        name=sec.text("name", "quadrotor"),
        mass_kg=sec.number("mass_kg", hi=100.0, **pos),
        g_m_s2=sec.number("g_m_s2", 9.0, 10.0),
        arm_m=sec.number("arm_m", hi=5.0, **pos),
        ixx_kg_m2=sec.number("ixx_kg_m2", hi=10.0, **pos),
        iyy_kg_m2=sec.number("iyy_kg_m2", hi=10.0, **pos),
        izz_kg_m2=sec.number("izz_kg_m2", hi=10.0, **pos),
        jr_kg_m2=sec.number("jr_kg_m2", 0.0, 1.0),
        thrust_coeff=sec.number("thrust_coeff", hi=1.0, **pos),
        drag_coeff=sec.number("drag_coeff", hi=1.0, **pos),
        omega_max_rad_s=sec.number("omega_max_rad_s", hi=1e5, **pos),
        rotor_limits=sec.boolean("rotor_limits", False),
    )


# --------------------------------------------------------------------------------------------
# Controllers
# --------------------------------------------------------------------------------------------
CHANNELS = ("x", "y", "z", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class ChannelGains:
    """One integral sliding-surface channel (docs/control-law.md). Units follow the channel's variable."""

    k1: float          # [1/s]   s = ė + k1 e + k2 ∫e
    k2: float          # [1/s^2]
    c2: float          # [1/s]   proportional reaching term
    gamma: float       # adaptation time constant of Γ̂: dΓ̂/dt = s / γ
    c_hat0: float      # initial switching gain Ĉ(0)
    alpha: float       # Eq. 26-28 normaliser
    eps: float         # Eq. 26-28 threshold ε on |s|
    phi_up: float      # adaptation rate while |s| > ε
    phi_down: float    # adaptation rate while |s| < ε
    c_hat_max: float   # projection bound of Ĉ
    gamma_max: float   # projection bound of |Γ̂|
    boundary: float    # Φ: tanh(s / Φ) boundary-layer width
    c1: float          # the benchmark's constant switching gain (sign(s))
    # noise-robust Ĉ adaptation (docs/control-law.md); all 0 = the paper's law
    adapt_filter_s: float = 0.0   # τ_f: Ĉ adapts on s low-passed with this time constant [s]
    adapt_noise_k: float = 0.0    # κ: dead zone ε' = max(ε, κ · rms(s − s_f))
    adapt_leak_1_s: float = 0.0   # λ: leakage dĈ/dt −= λ (Ĉ − Ĉ(0)) [1/s]
    # adaptive linear drag (outer channels only; docs/control-law.md); drag_gamma 0 = off
    drag_gamma: float = 0.0       # γ_θ of dθ̂/dt = s v_d / γ_θ
    drag_max_1_s: float = 0.0     # |θ̂| bound [1/s]


@dataclass(frozen=True)
class ConverterLimits:
    acc_xy_max_m_s2: float
    acc_z_min_m_s2: float
    acc_z_max_m_s2: float
    tilt_max_rad: float


@dataclass(frozen=True)
class AsmcConfig:
    channels: dict[str, ChannelGains]
    q_sign: int
    surface_init: str          # "zero_surface" | "zero_integral"
    limits: ConverterLimits
    filter_omega_rad_s: float
    filter_zeta: float

    def channel(self, name: str) -> ChannelGains:
        return self.channels[name]


@dataclass(frozen=True)
class PidConfig:
    """PX4-style cascade gains; the rate loop's output is an angular acceleration [rad/s^2]."""

    pos_p_xy: float
    pos_p_z: float
    vel_p_xy: float
    vel_i_xy: float
    vel_d_xy: float
    vel_p_z: float
    vel_i_z: float
    vel_d_z: float
    vel_i_max_m_s2: float
    vel_max_xy_m_s: float
    vel_max_z_m_s: float
    att_p: tuple[float, float, float]
    rate_p: tuple[float, float, float]
    rate_i: tuple[float, float, float]
    rate_d: tuple[float, float, float]
    rate_i_max_rad_s2: float
    rate_max_rad_s: tuple[float, float, float]


@dataclass(frozen=True)
class ControllerConfig:
    asmc: AsmcConfig
    pid: PidConfig
    source: str = ""


def _channel(sec: Section) -> ChannelGains:
    sec.reject_unknown({f.name for f in fields(ChannelGains)})
    pos = dict(lo=0.0, lo_open=True)
    g = ChannelGains(
        k1=sec.number("k1", hi=1e4, **pos),
        k2=sec.number("k2", 0.0, 1e5),
        c2=sec.number("c2", 0.0, 1e4),
        gamma=sec.number("gamma", hi=1e6, **pos),
        c_hat0=sec.number("c_hat0", 0.0, 1e4),
        alpha=sec.number("alpha", hi=1e6, **pos),
        eps=sec.number("eps", 0.0, 1e3),
        phi_up=sec.number("phi_up", 0.0, 1e4),
        phi_down=sec.number("phi_down", 0.0, 1e4),
        c_hat_max=sec.number("c_hat_max", 0.0, 1e4),
        gamma_max=sec.number("gamma_max", 0.0, 1e5),
        boundary=sec.number("boundary", hi=1e3, **pos),
        c1=sec.number("c1", 0.0, 1e4),
        adapt_filter_s=sec.number("adapt_filter_s", 0.0, 100.0, default=0.0),
        adapt_noise_k=sec.number("adapt_noise_k", 0.0, 100.0, default=0.0),
        adapt_leak_1_s=sec.number("adapt_leak_1_s", 0.0, 100.0, default=0.0),
        drag_gamma=sec.number("drag_gamma", 0.0, 1e4, default=0.0),
        drag_max_1_s=sec.number("drag_max_1_s", 0.0, 20.0, default=0.0),
    )
    if g.c_hat0 > g.c_hat_max:
        raise ConfigError(sec.path, sec.key("c_hat0"),
                          f"= {g.c_hat0:g} exceeds c_hat_max = {g.c_hat_max:g}; allowed: [0, c_hat_max]")
    return g


def _asmc(sec: Section) -> AsmcConfig:
    sec.reject_unknown({"q_sign", "surface_init", "channels", "converter", "command_filter"})
    chans = sec.section("channels")
    chans.reject_unknown(set(CHANNELS))
    conv = sec.section("converter")
    conv.reject_unknown({f.name for f in fields(ConverterLimits)})
    filt = sec.section("command_filter")
    filt.reject_unknown({"omega_rad_s", "zeta"})
    limits = ConverterLimits(
        acc_xy_max_m_s2=conv.number("acc_xy_max_m_s2", 0.0, 50.0, lo_open=True),
        acc_z_min_m_s2=conv.number("acc_z_min_m_s2", -9.0, 0.0),
        acc_z_max_m_s2=conv.number("acc_z_max_m_s2", 0.0, 50.0, lo_open=True),
        tilt_max_rad=conv.number("tilt_max_rad", 0.0, 1.4, lo_open=True),
    )
    return AsmcConfig(
        channels={name: _channel(chans.section(name)) for name in CHANNELS},
        q_sign=int(sec.choice("q_sign", (1, -1), 1)),
        surface_init=sec.choice("surface_init", ("zero_surface", "zero_integral"), "zero_surface"),
        limits=limits,
        filter_omega_rad_s=filt.number("omega_rad_s", 1.0, 500.0),
        filter_zeta=filt.number("zeta", 0.1, 5.0),
    )


def _pid(sec: Section) -> PidConfig:
    known = {f.name for f in fields(PidConfig)}
    sec.reject_unknown(known)
    kwargs: dict[str, Any] = {}
    for f in fields(PidConfig):
        if f.name in ("att_p", "rate_p", "rate_i", "rate_d", "rate_max_rad_s"):
            kwargs[f.name] = sec.vector(f.name, 3, 0.0, 1e4)
        else:
            kwargs[f.name] = sec.number(f.name, 0.0, 1e4)
    return PidConfig(**kwargs)


def controller_from_dict(data: dict[str, Any], source: str) -> ControllerConfig:
    """Validate an already-parsed controller mapping; `source` names it in errors."""
    root = Section(data, source, "")
    root.reject_unknown({"asmc", "pid"})
    return ControllerConfig(asmc=_asmc(root.section("asmc")), pid=_pid(root.section("pid")),
                            source=str(source))


def load_controller(path: str | Path) -> ControllerConfig:
    path = Path(path)
    return controller_from_dict(read_yaml(path), str(path))
