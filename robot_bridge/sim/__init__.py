"""The ARCSnake simulator backend, registered as ``"sim"`` (see ``docs/simulator.md``).

``make_backend("sim", geometry, realtime=False, seed=1, terrain="gravel")`` builds one; :class:`SimBackend`
documents the extras the app uses (``step``, ``reset``, ``set_terrain``, ``terrain``, ``TERRAINS``).
"""

from .backend import SimBackend
from .config import FaultConfig, LinkConfig, SimConfig, SimConfigError, load_sim_config, sim_config_from_dict
from .terrain import TERRAINS, Terrain, TerrainError, get_terrain

__all__ = [
    "TERRAINS",
    "FaultConfig",
    "LinkConfig",
    "SimBackend",
    "SimConfig",
    "SimConfigError",
    "Terrain",
    "TerrainError",
    "get_terrain",
    "load_sim_config",
    "sim_config_from_dict",
]
