"""Policy learning on generated datasets: robomimic v0.5 (BC-RNN, BC-Transformer, Diffusion Policy).

torch and robomimic are imported only inside this package, lazily (``pip install 'hybridgen[train]'``).
"""

from .presets import ALGOS, OBS_KINDS, PRESET_NAMES, get_preset, obs_spec

__all__ = ["ALGOS", "OBS_KINDS", "PRESET_NAMES", "get_preset", "obs_spec"]
