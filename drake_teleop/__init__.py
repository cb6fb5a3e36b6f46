"""drake_teleop: object-centred motion mappings for continuous bilateral teleoperation on Drake."""

__version__ = "0.1.0"
