"""Valve trials as episodes: recorded into a LeRobot dataset (:mod:`.record`), replayed
from their recorded actions (:mod:`.replay`), and transported to new layouts of the
block through a mapping or rigid segments (:mod:`.transport` and its parts: the source
episode, the layouts, the mapping, the rigid baseline; one run in :mod:`.transport_job`,
all of them, on a Dask cluster or in one process, by :mod:`.transport_run`)."""
