"""Validation of a :class:`~uavma.model.config.Config`'s values (types are checked while parsing; a
directly built Config is checked too): every error names the key and the allowed range."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from uavma.errors import ConfigError

if TYPE_CHECKING:  # the rules read a Config; config.py calls them (no import back at run time)
    from uavma.model.config import Action, Config, Point, Radio, Reward, Scenario, UavPower

#: Values of ``action.layer`` (SPEC §10-§12) and ``action.beam_frame`` (SPEC §10).
ACTION_LAYERS = ("paper", "feasible", "solved", "path")
BEAM_FRAMES = ("raw", "channel")


def _require(ok: bool, key: str, rule: str, value: Any) -> None:
    if not ok:
        raise ConfigError(f"{key}: {rule}, got {value!r}")


def validate(c: Config, sections: dict[str, type]) -> None:
    """Raise a ConfigError naming the first key whose value is out of its range (``sections``: each
    section's class)."""
    for section, cls in sections.items():
        if not isinstance(getattr(c, section), cls):
            raise ConfigError(f"{section}: expected a {cls.__name__}, got {type(getattr(c, section)).__name__}")
    _validate_scenario(c.scenario)
    _validate_radio(c.radio)
    _validate_power_and_reward(c.uav_power, c.reward)
    _validate_action(c.action, c.scenario, c.reward)


def _validate_scenario(s: Scenario) -> None:
    x0, x1, y0, y1 = s.area
    _require(x0 < x1 and y0 < y1, "scenario.area",
             "must be [x_min, x_max, y_min, y_max] with x_min < x_max and y_min < y_max", list(s.area))
    _require(s.altitude > 0, "scenario.altitude", "must be > 0 m", s.altitude)
    _require(s.slots >= 1, "scenario.slots", "must be an integer >= 1", s.slots)
    _require(s.slot_duration > 0, "scenario.slot_duration", "must be > 0 s", s.slot_duration)
    _require(s.max_speed > 0, "scenario.max_speed", "must be > 0 m/s", s.max_speed)
    _require(s.arrival_radius >= 0, "scenario.arrival_radius", "must be >= 0 m", s.arrival_radius)
    _require(len(s.iot_nodes) >= 1, "scenario.iot_nodes", "must list at least one node", list(s.iot_nodes))

    def inside(key: str, p: Point) -> None:
        _require(x0 <= p[0] <= x1 and y0 <= p[1] <= y1, key,
                 f"must lie inside the area x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}]", list(p))

    inside("scenario.start", s.start)
    inside("scenario.destination", s.destination)
    for i, p in enumerate(s.iot_nodes):
        inside(f"scenario.iot_nodes[{i}]", p)
    inside("scenario.covert_user", s.covert_user)
    inside("scenario.warden", s.warden)
    _require(isinstance(s.randomize_layout, bool), "scenario.randomize_layout", "must be true or false",
             s.randomize_layout)
    _require(s.min_separation >= 0, "scenario.min_separation", "must be >= 0 m", s.min_separation)
    _require(s.warden_radius >= 0, "scenario.warden_radius", "must be >= 0 m", s.warden_radius)
    _require(s.warden_radius_max >= 0, "scenario.warden_radius_max", "must be >= 0 m", s.warden_radius_max)
    if s.layouts_carry_radius:
        _require(s.warden_radius <= s.warden_radius_max, "scenario.warden_radius",
                 f"must be <= scenario.warden_radius_max ({s.warden_radius_max:g} m)", s.warden_radius)
    if s.randomize_layout:
        # a necessary condition for drawing M + 4 points (nodes, covert user, Warden, start,
        # destination) pairwise min_separation apart: their discs of radius min_separation/2 fit
        count = len(s.iot_nodes) + 4
        need = count * math.pi * (s.min_separation / 2) ** 2
        _require(need <= 0.5 * (x1 - x0) * (y1 - y0), "scenario.min_separation",
                 f"is too large to place {count} points that far apart in the area (allowed: <= "
                 f"{2 * math.sqrt(0.5 * (x1 - x0) * (y1 - y0) / (count * math.pi)):.1f} m)", s.min_separation,)
    reach = s.max_speed * s.slots * s.slot_duration + s.arrival_radius
    gap = math.dist(s.start, s.destination)
    _require(gap <= reach, "scenario.destination",
             f"is {gap:.1f} m from the start but at most max_speed*slots*slot_duration + arrival_radius = {reach:.1f} "
             "m can be flown", list(s.destination),)


def _validate_radio(r: Radio) -> None:
    _require(r.antennas >= 1, "radio.antennas", "must be an integer >= 1", r.antennas)
    _require(r.wavelength > 0, "radio.wavelength", "must be > 0 m", r.wavelength)
    _require(r.array_length > 0, "radio.array_length", "must be > 0 m", r.array_length)
    need = (r.antennas - 1) * r.wavelength / 2
    if need > r.array_length * (1 + 1e-12):
        n_max = int(math.floor(r.array_length / (r.wavelength / 2) + 1e-9)) + 1
        raise ConfigError(
            f"radio.antennas: N = {r.antennas} antennas need (N-1)*lambda/2 = {need:g} m but array_length L = "
            f"{r.array_length:g} m; allowed: 1 <= N <= {n_max} for this L and lambda"
        )
    for k in ("iot", "covert", "warden"):
        a = getattr(r.pathloss_exponent, k)
        _require(a > 0, f"radio.pathloss_exponent.{k}", "must be > 0", a)
    _require(0 < r.eh_efficiency <= 1, "radio.eh_efficiency", "must be in (0, 1]", r.eh_efficiency)
    _require(r.max_power_w > 0, "radio.max_power_w", "must be > 0 W", r.max_power_w)
    _require(0 < r.covertness < 1, "radio.covertness", "must be in (0, 1)", r.covertness)
    _require(r.steering in ("paper", "ula"), "radio.steering", "must be 'paper' or 'ula'", r.steering)


def _validate_power_and_reward(u: UavPower, w: Reward) -> None:
    for k in ("P0", "Pi", "d0", "rho", "s", "A"):
        _require(getattr(u, k) >= 0, f"uav_power.{k}", "must be >= 0", getattr(u, k))
    _require(u.U_tip > 0, "uav_power.U_tip", "must be a speed > 0 m/s", u.U_tip)
    _require(u.v0 > 0, "uav_power.v0", "must be a speed > 0 m/s", u.v0)
    _require(u.P0 + u.Pi > 0, "uav_power.P0", "P0 + Pi (hover power) must be > 0 W", u.P0 + u.Pi)

    for k in ("boundary_penalty", "covert_penalty", "arrival_bonus"):
        _require(getattr(w, k) >= 0, f"reward.{k}", "must be >= 0", getattr(w, k))


def _validate_action(a: Action, s: Scenario, w: Reward) -> None:
    _require(a.layer in ACTION_LAYERS, "action.layer", f"must be one of {', '.join(map(repr, ACTION_LAYERS))}", a.layer)
    _require(a.beam_frame in BEAM_FRAMES, "action.beam_frame", f"must be one of {', '.join(map(repr, BEAM_FRAMES))}",
             a.beam_frame)
    _require(isinstance(a.null_energy_at_user, bool), "action.null_energy_at_user", "must be true or false",
             a.null_energy_at_user)
    _require(a.projection_penalty >= 0, "action.projection_penalty", "must be >= 0", a.projection_penalty)
    if a.layer in ("feasible", "solved", "path"):
        # a radius of 0 asks for q_T == q_d exactly, which floating-point flight cannot guarantee
        _require(s.arrival_radius > 0, "scenario.arrival_radius",
                 f"must be > 0 m with action.layer: {a.layer} (it guarantees arrival within the radius)",
                 s.arrival_radius)
    if a.layer in ("solved", "path"):  # the solved beams maximize the objective's energy and rate terms
        for key in ("w_energy", "w_rate"):
            _require(getattr(w, key) >= 0, f"reward.{key}", f"must be >= 0 with action.layer: {a.layer}",
                     getattr(w, key))
