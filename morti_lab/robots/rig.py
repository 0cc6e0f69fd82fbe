"""The rig's non-idealities, the ``robot.rig`` section of every robot (docs/robot.md,
"Non-idealities"): gearbox backlash, joint and rail friction, the boom's carriage, a soft foot
contact, contact loss, actuation and sensor latency and the current loop's bandwidth. Each is a
plain number, 0 (off) by default, so that a calibration can free it and a randomisation draw it.

The physical ones go into the simulators' models (:meth:`RigConfig.physical`); the ones on the
command and observation paths run in :mod:`morti_lab.backends.rig` (:meth:`RigConfig.in_loop`).
"""

from __future__ import annotations

from dataclasses import dataclass

from morti_lab.config import RangeError, check_range, defaults_from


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
