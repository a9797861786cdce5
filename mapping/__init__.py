"""From commands and master motion to needle-tip motion."""

from mapping.coarse import CoarseConfig, CoarseMapper, load_coarse_config

__all__ = ["CoarseConfig", "CoarseMapper", "load_coarse_config"]
