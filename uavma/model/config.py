"""Configuration of a scenario: the ``paper`` preset, YAML/TOML files and validation (SPEC §3–§4).

A :class:`Config` is an immutable tree of five sections (``scenario``, ``radio``, ``uav_power``,
``reward``, ``action``).  ``Config()`` is the paper preset; every key of a file is optional and overrides the
preset.  Anything impossible is rejected with a :class:`ConfigError` whose message names the
dotted key and the allowed range, e.g. ``radio.covertness: must be in (0, 1), got 1.5``.

Units are SI unless the key says ``_db``/``_dbm``/``_w``.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from uavma.errors import ConfigError
from uavma.model._validation import ACTION_LAYERS, BEAM_FRAMES, validate

__all__ = ["Config", "ConfigError", "split_assignment", "parse_assignments", "Scenario", "Radio", "PathlossExponent",
           "UavPower", "Reward", "Action", "ACTION_LAYERS", "BEAM_FRAMES"]


Point = tuple[float, float]


@dataclass(frozen=True)
class Scenario:
    """Geometry and time (SPEC §1). Positions are (x, y) in metres; ground entities are at z = 0."""

    area: tuple[float, float, float, float] = (0.0, 300.0, 0.0, 300.0)  # x_min, x_max, y_min, y_max
    altitude: float = 60.0  # z_u, m
    start: Point = (0.0, 0.0)
    destination: Point = (280.0, 280.0)
    slots: int = 40  # T
    slot_duration: float = 1.0  # delta, s
    max_speed: float = 35.0  # v_max, m/s
    arrival_radius: float = 10.0  # m
    iot_nodes: tuple[Point, ...] = ((50.0, 150.0), (150.0, 250.0), (200.0, 60.0), (260.0, 170.0))
    covert_user: Point = (100.0, 230.0)
    warden: Point = (260.0, 40.0)
    # a new layout of IoT nodes, covert user and Warden per episode, drawn from the reset seed
    randomize_layout: bool = False
    min_separation: float = 30.0  # m, between any two of nodes, covert user, Warden, start, destination
    warden_radius: float = 0.0  # m: covertness must hold for every Warden position this close to `warden`
    # m: > 0 makes the radius part of the layout: random layouts draw it uniformly in [0, this], and
    # the observation carries it (docs/generalization.md, "An uncertain Warden")
    warden_radius_max: float = 0.0

    @property
    def layouts_carry_radius(self) -> bool:
        """Whether every layout has a Warden radius of its own (``warden_radius_max > 0``)."""
        return self.warden_radius_max > 0


@dataclass(frozen=True)
class PathlossExponent:
    """Path-loss exponents alpha of the links to the IoT nodes, the covert user and the Warden."""

    iot: float = 2.0
    covert: float = 2.0
    warden: float = 2.0


@dataclass(frozen=True)
class Radio:
    """Antenna array, channel and transmitter (SPEC §2–§3)."""

    antennas: int = 5  # N
    array_length: float = 1.0  # L, m
    wavelength: float = 0.125  # lambda, m
    ref_gain_db: float = -40.0  # beta_0 at 1 m, dB
    pathloss_exponent: PathlossExponent = field(default_factory=PathlossExponent)
    noise_dbm: float = -140.0  # sigma^2 of every receiver, dBm
    eh_efficiency: float = 0.6  # eta
    max_power_w: float = 1.0  # p_max, W
    covertness: float = 0.1  # xi: a slot is covert when xi* >= 1 - xi
    steering: str = "paper"  # "paper" (as printed) or "ula" (physical direction cosine)

    @property
    def ref_gain(self) -> float:
        """beta_0 as a linear power ratio."""
        return 10.0 ** (self.ref_gain_db / 10.0)

    @property
    def noise_power_w(self) -> float:
        """sigma^2 in W."""
        return 10.0 ** ((self.noise_dbm - 30.0) / 10.0)


@dataclass(frozen=True)
class UavPower:
    """Rotary-wing propulsion model constants (Zeng et al. 2019); powers in W, speeds in m/s."""

    P0: float = 79.86  # blade profile power in hover
    Pi: float = 88.63  # induced power in hover
    U_tip: float = 120.0  # rotor tip speed
    v0: float = 4.03  # mean rotor induced velocity in hover
    d0: float = 0.6  # fuselage drag ratio
    rho: float = 1.225  # air density, kg/m^3
    s: float = 0.05  # rotor solidity
    A: float = 0.503  # rotor disc area, m^2


@dataclass(frozen=True)
class Reward:
    """Weights of the normalized reward (SPEC §6)."""

    w_energy: float = 1.0
    w_rate: float = 1.0
    w_propulsion: float = 1.0
    w_shaping: float = 0.02  # per metre of progress towards the destination
    boundary_penalty: float = 2.0
    covert_penalty: float = 2.0
    arrival_bonus: float = 10.0


@dataclass(frozen=True)
class Action:
    """How a normalized action becomes a physical one (SPEC §10; docs/action-layer.md).

    ``layer``: ``paper`` is the paper's projection (SPEC §6) alone; ``feasible`` adds the exact
    covert, interference and arrival projections, so that every slot is covert and every episode
    arrives whatever the agent does; ``solved`` (SPEC §11) leaves the agent the velocity and the
    antennas, projects the velocity for arrival and takes each slot's precoders from
    :func:`uavma.solve_beams`.  ``projection_penalty`` is subtracted from the reward per unit
    of normalized distance the layer moved the action (velocity over ``v_max``, precoders
    over ``sqrt(p_max)``).  ``beam_frame: channel`` reads the precoder entries as coefficients on the
    current channel directions of the covert user and the IoT nodes instead of per-antenna values.
    """

    layer: str = "paper"
    null_energy_at_user: bool = True  # feasible layer: w_e onto the complement of h_c
    projection_penalty: float = 1.0  # chosen by measurement on the preset (docs/action-layer.md)
    beam_frame: str = "raw"


_SECTIONS = {"scenario": Scenario, "radio": Radio, "uav_power": UavPower, "reward": Reward, "action": Action}


@dataclass(frozen=True)
class Config:
    """The whole configuration. ``Config()`` is the paper preset (SPEC §3)."""

    scenario: Scenario = field(default_factory=Scenario)
    radio: Radio = field(default_factory=Radio)
    uav_power: UavPower = field(default_factory=UavPower)
    reward: Reward = field(default_factory=Reward)
    action: Action = field(default_factory=Action)

    def __post_init__(self) -> None:
        validate(self, _SECTIONS)

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def preset(cls, name: str = "paper") -> "Config":
        """A named preset; only ``paper`` exists."""
        if name != "paper":
            raise ConfigError(f"preset: unknown preset {name!r}; allowed: 'paper'")
        return cls()

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None, base: "Config | None" = None) -> "Config":
        """Build from a nested mapping whose keys override ``base`` (the preset by default)."""
        merged = (base or cls()).to_dict()
        _merge(merged, data or {}, prefix="")
        return _build(merged)

    def same_as_stored(self, stored: Mapping[str, Any] | None) -> bool:
        """Whether ``stored`` (a ``to_dict()`` written earlier, e.g. in an experiment's record) is this
        config: read over the preset, so that a record made before a key existed, which holds that
        key's default, still matches (a key since removed does not)."""
        try:
            return stored is not None and Config.from_dict(stored).to_dict() == self.to_dict()
        except ConfigError:
            return False

    @classmethod
    def from_file(cls, path: str | Path) -> "Config":
        """Load a YAML (``.yaml``/``.yml``) or TOML (``.toml``) file over the preset."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"config file {str(path)!r}: cannot read ({exc.strerror})") from None
        try:
            if path.suffix.lower() == ".toml":
                data = tomllib.loads(text)
            else:
                data = yaml.safe_load(text)
        except (yaml.YAMLError, tomllib.TOMLDecodeError) as exc:
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ConfigError(f"config file {str(path)!r}: not valid {path.suffix or 'YAML'}: {first}") from None
        if data is not None and not isinstance(data, Mapping):
            raise ConfigError(f"config file {str(path)!r}: top level must be a mapping of sections")
        return cls.from_dict(data)

    @classmethod
    def coerce(cls, config: "Config | Mapping[str, Any] | str | Path | None") -> "Config":
        """Accept a Config, a mapping, a file path or None (the preset)."""
        if config is None:
            return cls()
        if isinstance(config, Config):
            return config
        if isinstance(config, Mapping):
            return cls.from_dict(config)
        if isinstance(config, (str, Path)):
            return cls.from_file(config)
        raise ConfigError(f"config: expected a Config, mapping or file path, got {type(config).__name__}")

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Config":
        """A copy with dotted keys replaced, e.g. ``{"radio.covertness": 0.05}``."""
        nested: dict[str, Any] = {}
        for dotted, value in overrides.items():
            parts = dotted.split(".")
            node = nested
            for part in parts[:-1]:
                node = node.setdefault(part, {})
                if not isinstance(node, dict):
                    raise ConfigError(f"{dotted}: conflicts with another override")
            node[parts[-1]] = value
        return Config.from_dict(nested, base=self)

    # -- export -------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (lists, floats, ints, str) that ``from_dict``/``from_file`` accept."""
        return _plain(dataclasses.asdict(self))

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None)

    def save(self, path: str | Path) -> None:
        """Write as YAML atomically (temp file, then rename)."""
        from uavma._io import atomic_write_text

        atomic_write_text(path, self.to_yaml())

    # -- derived quantities -------------------------------------------------------------------
    @property
    def num_iot(self) -> int:
        return len(self.scenario.iot_nodes)


# ---------------------------------------------------------------------------------------------
# parsing


def split_assignment(item: str, option: str, form: str = "KEY=VALUE") -> tuple[str, str]:
    """``"key=text"`` -> ``("key", "text")``; anything else is a ConfigError naming ``option``."""
    key, sep, text = item.partition("=")
    if not sep or not key.strip() or not text.strip():
        raise ConfigError(f"{option}: expected {form}, got {item!r}")
    return key.strip(), text


def parse_assignments(items: Sequence[str], option: str) -> dict[str, Any]:
    """``["a.b=1", "c=[1, 2]"]`` -> ``{"a.b": 1, "c": [1, 2]}``: KEY=VALUE pairs of the command
    line (``--set``, ``--hp``), each VALUE parsed as YAML."""
    out: dict[str, Any] = {}
    for item in items:
        key, text = split_assignment(item, option)
        try:
            out[key] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ConfigError(f"{option} {key}: value {text!r} is not valid YAML") from None
    return out


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _merge(target: dict[str, Any], data: Mapping[str, Any], prefix: str) -> None:
    """Overlay ``data`` on ``target``, rejecting unknown keys."""
    for key, value in data.items():
        dotted = f"{prefix}{key}"
        if not isinstance(key, str) or key not in target:
            allowed = ", ".join(sorted(target))
            raise ConfigError(f"{dotted}: unknown key; allowed keys{' in ' + prefix[:-1] if prefix else ''}: {allowed}")
        if isinstance(target[key], dict):
            if not isinstance(value, Mapping):
                raise ConfigError(f"{dotted}: expected a mapping with keys {', '.join(target[key])}, got {value!r}")
            _merge(target[key], value, prefix=f"{dotted}.")
        else:
            target[key] = value


def _number(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{key}: expected a finite number, got {value!r}")
    return value


def _boolean(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{key}: expected true or false, got {value!r}")
    return value


def _integer(key: str, value: Any) -> int:
    number = _number(key, value)
    if number != int(number):
        raise ConfigError(f"{key}: expected an integer, got {value!r}")
    return int(number)


def _point(key: str, value: Any) -> Point:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        raise ConfigError(f"{key}: expected a point [x, y] in metres, got {value!r}")
    return (_number(f"{key}[0]", value[0]), _number(f"{key}[1]", value[1]))


def _build(d: dict[str, Any]) -> Config:
    s, r, u, w, a = d["scenario"], d["radio"], d["uav_power"], d["reward"], d["action"]
    area = s["area"]
    if isinstance(area, (str, bytes)) or not hasattr(area, "__len__") or len(area) != 4:
        raise ConfigError(f"scenario.area: expected [x_min, x_max, y_min, y_max], got {area!r}")
    nodes = s["iot_nodes"]
    if isinstance(nodes, (str, bytes)) or not hasattr(nodes, "__len__"):
        raise ConfigError(f"scenario.iot_nodes: expected a list of points [[x, y], ...], got {nodes!r}")
    scenario = Scenario(
        area=tuple(_number(f"scenario.area[{i}]", a) for i, a in enumerate(area)),  # type: ignore[arg-type]
        altitude=_number("scenario.altitude", s["altitude"]),
        start=_point("scenario.start", s["start"]),
        destination=_point("scenario.destination", s["destination"]),
        slots=_integer("scenario.slots", s["slots"]),
        slot_duration=_number("scenario.slot_duration", s["slot_duration"]),
        max_speed=_number("scenario.max_speed", s["max_speed"]),
        arrival_radius=_number("scenario.arrival_radius", s["arrival_radius"]),
        iot_nodes=tuple(_point(f"scenario.iot_nodes[{i}]", p) for i, p in enumerate(nodes)),
        covert_user=_point("scenario.covert_user", s["covert_user"]),
        warden=_point("scenario.warden", s["warden"]),
        randomize_layout=_boolean("scenario.randomize_layout", s["randomize_layout"]),
        min_separation=_number("scenario.min_separation", s["min_separation"]),
        warden_radius=_number("scenario.warden_radius", s["warden_radius"]),
        warden_radius_max=_number("scenario.warden_radius_max", s["warden_radius_max"]),
    )
    radio = Radio(
        antennas=_integer("radio.antennas", r["antennas"]),
        array_length=_number("radio.array_length", r["array_length"]),
        wavelength=_number("radio.wavelength", r["wavelength"]),
        ref_gain_db=_number("radio.ref_gain_db", r["ref_gain_db"]),
        pathloss_exponent=PathlossExponent(
            **{k: _number(f"radio.pathloss_exponent.{k}", v) for k, v in r["pathloss_exponent"].items()}
        ),
        noise_dbm=_number("radio.noise_dbm", r["noise_dbm"]),
        eh_efficiency=_number("radio.eh_efficiency", r["eh_efficiency"]),
        max_power_w=_number("radio.max_power_w", r["max_power_w"]),
        covertness=_number("radio.covertness", r["covertness"]),
        steering=r["steering"],
    )
    uav_power = UavPower(**{k: _number(f"uav_power.{k}", v) for k, v in u.items()})
    reward = Reward(**{k: _number(f"reward.{k}", v) for k, v in w.items()})
    action = Action(
        layer=a["layer"],
        null_energy_at_user=_boolean("action.null_energy_at_user", a["null_energy_at_user"]),
        projection_penalty=_number("action.projection_penalty", a["projection_penalty"]),
        beam_frame=a["beam_frame"],
    )
    return Config(scenario=scenario, radio=radio, uav_power=uav_power, reward=reward, action=action)
