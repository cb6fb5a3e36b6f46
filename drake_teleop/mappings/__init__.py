"""Drake-free motion mappings: poses, quaternions, and the mapping methods.

``IterativeMapping`` (paper Section IV), ``FlowMapping`` (Section V) and ``DirectMapping``
(the baseline) share one contract, defined by :class:`Mapping`.
"""

from drake_teleop.mappings import quaternion
from drake_teleop.mappings.base import (
    FitReport,
    Mapping,
    MappingFileError,
    load_mapping,
    mapping_errors,
    register_mapping,
)
from drake_teleop.mappings.direct import DirectMapping
from drake_teleop.mappings.flow.mapping import FlowMapping
from drake_teleop.mappings.iterative.mapping import IterativeMapping
from drake_teleop.mappings.poses import (
    MappingInputError,
    Poses,
    check_fit_data,
)

__all__ = [
    "DirectMapping",
    "FitReport",
    "FlowMapping",
    "IterativeMapping",
    "Mapping",
    "MappingFileError",
    "MappingInputError",
    "Poses",
    "check_fit_data",
    "load_mapping",
    "mapping_errors",
    "quaternion",
    "register_mapping",
]
