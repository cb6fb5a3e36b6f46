"""The command-line choice of each side's interface (``--local``, ``--remote``,
``--lcm-url``, ``--fake-driver``), applied to a :class:`BilateralTeleopConfig`."""

from dataclasses import dataclass

from drake_teleop.hardware.interface_config import INTERFACES

#: The in-process LCM of ``--fake-driver``: each side gets its own ``DrakeLcm`` on it.
IN_PROCESS_URL = "memq://"


@dataclass
class RobotInterfaces:
    """Which side talks to a robot over LCM, where, and whether its driver is simulated
    in this process.

    Attributes:
        local, remote: ``"sim"``, ``"lcm"`` or ``None`` (keep the config's choice).
        lcm_url: overrides both LCM sides' ``interface.lcm_url`` when not ``None``.
        fake_driver: simulate every LCM side's driver in this process, each on its own
            in-process LCM (``memq://``).
    """

    local: str | None = None
    remote: str | None = None
    lcm_url: str | None = None
    fake_driver: bool = False

    def validate(self) -> None:
        """Raises ``ValueError`` naming the bad option."""
        for name in ("local", "remote"):
            v = getattr(self, name)
            if v is not None and v not in INTERFACES:
                raise ValueError(f"--{name} must be one of {INTERFACES}, got {v!r}")
        if self.fake_driver and self.lcm_url is not None:
            raise ValueError(
                "--fake-driver runs the driver in this process on an in-process LCM; "
                "--lcm-url is for a driver elsewhere (drop one of them)"
            )

    def apply(self, config) -> dict:
        """Sets the interfaces in ``config`` (in place); returns the keyword arguments of
        ``MakeBilateralTeleopDiagram`` (``lcm``: each faked side's in-process LCM; the
        faked sides go into ``config.fake_drivers``)."""
        self.validate()
        for side in ("local", "remote"):
            iface = getattr(config, side).interface
            if getattr(self, side) is not None:
                iface.kind = getattr(self, side)
            if iface.is_lcm and self.lcm_url is not None:
                iface.lcm_url = self.lcm_url
        lcm_sides = [s for s in ("local", "remote") if getattr(config, s).interface.is_lcm]
        if self.fake_driver and not lcm_sides:
            raise ValueError("--fake-driver needs --local lcm or --remote lcm")
        if not self.fake_driver:
            return {}
        from pydrake.lcm import DrakeLcm

        for side in lcm_sides:
            getattr(config, side).interface.lcm_url = IN_PROCESS_URL
        config.fake_drivers = list(lcm_sides)
        return {"lcm": {side: DrakeLcm(IN_PROCESS_URL) for side in lcm_sides}}

    @property
    def any_lcm(self) -> bool:
        return "lcm" in (self.local, self.remote)


def add_interface_arguments(parser) -> None:
    """Adds ``--local``, ``--remote``, ``--lcm-url`` and ``--fake-driver`` to ``parser``."""
    for side, who in (("local", "the operator's robot"), ("remote", "the teleoperated robot")):
        parser.add_argument(
            f"--{side}",
            choices=INTERFACES,
            default=None,
            help=f"{who}: simulated (sim) or a Panda driver over LCM (lcm) "
            "(default: the config's, sim)",
        )
    parser.add_argument(
        "--lcm-url",
        default=None,
        help="LCM URL of the lcm side(s) (default: the config's, else LCM's default)",
    )
    parser.add_argument(
        "--fake-driver",
        action="store_true",
        help="simulate the lcm side's Panda driver in this process (in-process LCM)",
    )


def interfaces_from_args(args) -> RobotInterfaces:
    return RobotInterfaces(
        local=args.local, remote=args.remote, lcm_url=args.lcm_url, fake_driver=args.fake_driver
    )


__all__ = ["IN_PROCESS_URL", "RobotInterfaces", "add_interface_arguments", "interfaces_from_args"]
