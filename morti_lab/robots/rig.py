"""The rig's non-idealities, the ``robot.rig`` section of every robot (docs/robot.md,
"Non-idealities"): gearbox backlash, joint and rail friction, the boom's carriage, a soft foot
contact, contact loss, actuation and sensor latency and the current loop's bandwidth. Each is a
plain number, 0 (off) by default, so that a calibration can free it and a randomisation draw it
(``robot.randomize``: :class:`RandomizeConfig`, :func:`drawn_rig`).

The physical ones go into the simulators' models (:meth:`RigConfig.physical`); the ones on the
command and observation paths run in :mod:`morti_lab.backends.rig` (:meth:`RigConfig.in_loop`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from morti_lab.config import RangeError, check_range, defaults_from

RANDOMIZE_STREAM = 6
"""Child stream of the rollout seed for the draws of ``robot.randomize`` (then draw, key)."""

NON_IDEALITIES: dict[str, tuple[str, ...]] = {
    "backlash": ("backlash_deg",),
    "joint_friction": ("joint_coulomb_nm",),
    "joint_viscous": ("joint_viscous_nms",),
    "rail_friction": ("rail_friction_n",),
    "carriage": ("carriage_mass_kg",),
    "soft_feet": ("foot_stiffness_n_per_m", "foot_damping_ns_per_m"),
    "contact_loss": ("contact_loss_rate_hz", "contact_loss_s"),
    "actuation_latency": ("actuation_latency_ticks",),
    "current_loop": ("current_bandwidth_hz",),
    "sensor_latency": ("sensor_latency_ticks",),
}
"""Each non-ideality by name and the ``rig`` keys that make it (switched on and off together:
a contact loss is its rate and its duration, a soft foot its stiffness and damping)."""


def non_idealities_on(rig: dict[str, Any]) -> list[str]:
    """The non-idealities of the ``rig`` section ``rig`` that are on (a key above 0), in the
    order of :data:`NON_IDEALITIES`."""
    return [name for name, keys in NON_IDEALITIES.items() if any(rig.get(k, 0) for k in keys)]


def with_only(rig: dict[str, Any], names: list[str] | tuple[str, ...]) -> dict[str, Any]:
    """``rig`` with the non-idealities ``names`` as they are and every other one off (its keys
    0)."""
    unknown = sorted(set(names) - set(NON_IDEALITIES))
    if unknown:
        raise ValueError(f"unknown non-ideality {unknown[0]!r}; known: "
                         f"{', '.join(NON_IDEALITIES)}")
    kept = {key for name in names for key in NON_IDEALITIES[name]}
    return {key: (value if key in kept else type(value)(0)) for key, value in rig.items()}


@dataclass(frozen=True)
@defaults_from("robot/morti.yaml", "rig")
class RigConfig:
    backlash_deg: float  # deg, free play of each hip and knee gearbox at the joint
    joint_coulomb_nm: float  # N m, Coulomb (dry) friction of every leg joint
    joint_viscous_nms: float  # N m s/rad, viscous friction beyond the motors' damping
    rail_friction_n: float  # N, Coulomb friction of the carriage along the rail
    carriage_mass_kg: float  # kg, carriage sliding in x and z with the body, not pitching
    foot_stiffness_n_per_m: float  # N/m, normal stiffness of a foot's contact; 0: the backend's
    foot_damping_ns_per_m: float  # N s/m, normal damping of a foot's contact
    contact_loss_rate_hz: float  # 1/s per foot: starts of a contact loss
    contact_loss_s: float  # s, duration of each contact loss
    actuation_latency_ticks: int  # control ticks from a command to the drivers
    current_bandwidth_hz: float  # Hz, -3 dB bandwidth of the current loop; 0: ideal
    sensor_latency_ticks: int  # control ticks from a reading to the controller

    def __post_init__(self) -> None:
        check_range(self, "backlash_deg", 0.0, 20.0)
        check_range(self, "joint_coulomb_nm", 0.0, None)
        check_range(self, "joint_viscous_nms", 0.0, None)
        check_range(self, "rail_friction_n", 0.0, None)
        check_range(self, "carriage_mass_kg", 0.0, None)
        check_range(self, "foot_stiffness_n_per_m", 0.0, None)
        check_range(self, "foot_damping_ns_per_m", 0.0, None)
        check_range(self, "contact_loss_rate_hz", 0.0, None)
        check_range(self, "contact_loss_s", 0.0, 10.0)
        check_range(self, "current_bandwidth_hz", 0.0, None)
        for name in ("actuation_latency_ticks", "sensor_latency_ticks"):
            value = getattr(self, name)
            if value != int(value):
                raise RangeError(name, value, "must be a whole number of control ticks")
            object.__setattr__(self, name, int(value))
            check_range(self, name, 0, 1000)
        if self.foot_damping_ns_per_m > 0 and self.foot_stiffness_n_per_m == 0:
            raise RangeError("foot_damping_ns_per_m", self.foot_damping_ns_per_m,
                             "needs foot_stiffness_n_per_m > 0 (the soft contact is both)")

    @property
    def soft_feet(self) -> bool:
        """Whether the feet's contact is the rig's spring-damper (else the backend's)."""
        return self.foot_stiffness_n_per_m > 0

    @property
    def in_loop(self) -> bool:
        """Whether a non-ideality on the command or observation path is on (backlash, contact
        loss, latencies, the current loop): the backend then runs inside a
        :class:`morti_lab.backends.rig.RigBackend`."""
        return (self.backlash_deg > 0 or self.contact_loss_rate_hz > 0
                or self.actuation_latency_ticks > 0 or self.sensor_latency_ticks > 0
                or self.current_bandwidth_hz > 0)

    def check_mount(self, mount: str, carriage: bool) -> None:
        """The rail's keys need a rail mount; the carriage needs a boom (``carriage``)."""
        if mount != "rail" and self.rail_friction_n > 0:
            raise RangeError("rig.rail_friction_n", self.rail_friction_n,
                             f"needs mount: rail (this robot is on mount: {mount})")
        if not carriage and self.carriage_mass_kg > 0:
            raise RangeError("rig.carriage_mass_kg", self.carriage_mass_kg,
                             "Morti's boom only: a file robot's mount has no carriage")


@dataclass(frozen=True)
@defaults_from("robot/morti.yaml", "randomize")
class RandomizeConfig:
    spread: float  # each rig key that is on, drawn uniformly within ±spread of its value (0: off)
    draws: int  # draws of the rig per rollout; its cost is their mean

    def __post_init__(self) -> None:
        check_range(self, "spread", 0.0, 1.0)
        check_range(self, "draws", 1, 100)


def drawn_rig(rig: dict[str, Any], spread: float, seed: int, draw: int) -> dict[str, Any]:
    """The ``rig`` section with every key that is on drawn uniformly within ±``spread`` of its
    value, each key from its own child stream of the seed (``(seed, RANDOMIZE_STREAM, draw,
    key)``), so one key's draw does not move when another is switched off; whole ticks are
    rounded. Keys that are off stay off."""
    drawn = dict(rig)
    for index, field in enumerate(fields(RigConfig)):
        value = rig.get(field.name, 0)
        if not value:
            continue
        rng = np.random.default_rng((seed, RANDOMIZE_STREAM, draw, index))
        scaled = float(value) * (1.0 + spread * rng.uniform(-1.0, 1.0))
        drawn[field.name] = int(round(scaled)) if field.type in (int, "int") else scaled
    return drawn
