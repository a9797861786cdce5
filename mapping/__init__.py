"""From commands and master motion to needle-tip motion."""

from mapping.coarse import CoarseConfig, CoarseMapper, load_coarse_config
from mapping.fine import FINE_COMMANDS, FineAxis, FineConfig, FineMapper, load_fine_config

__all__ = [
    "FINE_COMMANDS",
    "CoarseConfig",
    "CoarseMapper",
    "FineAxis",
    "FineConfig",
    "FineMapper",
    "load_coarse_config",
    "load_fine_config",
]
