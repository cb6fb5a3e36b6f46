"""Valve trials as episodes: recorded into a LeRobot dataset (:mod:`.record`), replayed
from their recorded actions (:mod:`.replay`), and transported to new layouts of the
block through a mapping or rigid segments (:mod:`.transport`)."""
