"""robomimic v0.5 (``praxis-robomimic``) behind one door: lazy import and the fixes we rely on.

Everything in :mod:`hybridgen.training` reaches robomimic and torch through :func:`robomimic_modules`;
nothing else in hybridgen imports them. Two behaviours of robomimic v0.5 are changed here:

* Diffusion Policy builds ``ConditionalUnet1D`` with its defaults ([256, 512, 1024], embedding 256,
  kernel 5, 8 groups) whatever ``algo.unet.*`` says. :func:`install_fixes` registers a subclass
  under the same algorithm name that builds the UNet from the config, so training, checkpoints and
  ``policy_from_checkpoint`` all see the configured network.
* Its import prints a "no private macro file" warning; we import it quietly.
"""

from __future__ import annotations

import contextlib
import functools
import io
from types import SimpleNamespace

from ..errors import require_package

_STATE: dict = {}


def robomimic_modules() -> SimpleNamespace:
    """torch and the robomimic modules training uses, imported once (with the fixes installed)."""
    if "ns" in _STATE:
        return _STATE["ns"]
    torch = require_package("torch", "train")
    with contextlib.redirect_stdout(io.StringIO()):
        require_package("robomimic", "train", "praxis-robomimic==0.5.0")
        import robomimic.algo.diffusion_policy as dp
        import robomimic.models.diffusion_policy_nets as dp_nets
        import robomimic.utils.file_utils as file_utils
        import robomimic.utils.obs_utils as obs_utils
        import robomimic.utils.torch_utils as torch_utils
        import robomimic.utils.train_utils as train_utils
        from robomimic.algo import RolloutPolicy, algo_factory
        from robomimic.algo import algo as algo_module
        from robomimic.config import config_factory
        from robomimic.utils.dataset import SequenceDataset
    ns = SimpleNamespace(
        torch=torch, dp=dp, dp_nets=dp_nets, file_utils=file_utils, obs_utils=obs_utils, torch_utils=torch_utils,
        train_utils=train_utils, algo_factory=algo_factory, algo_module=algo_module, config_factory=config_factory,
        RolloutPolicy=RolloutPolicy, SequenceDataset=SequenceDataset,
    )
    install_fixes(ns)
    _STATE["ns"] = ns
    return ns


def install_fixes(rm: SimpleNamespace) -> None:
    """Register the configured-UNet Diffusion Policy under robomimic's ``diffusion_policy`` name."""
    base = rm.dp.DiffusionPolicyUNet
    if getattr(base, "_hybridgen_fixed", False):
        return

    class ConfiguredUNetDiffusionPolicy(base):
        """robomimic's DiffusionPolicyUNet with ``algo.unet.*`` honoured."""

        _hybridgen_fixed = True

        def _create_networks(self) -> None:
            unet = self.algo_config.unet
            original = rm.dp_nets.ConditionalUnet1D
            rm.dp_nets.ConditionalUnet1D = functools.partial(
                original,
                diffusion_step_embed_dim=int(unet.diffusion_step_embed_dim),
                down_dims=[int(d) for d in unet.down_dims],
                kernel_size=int(unet.kernel_size),
                n_groups=int(unet.n_groups),
            )
            try:
                super()._create_networks()
            finally:
                rm.dp_nets.ConditionalUnet1D = original

    def factory(algo_config):  # noqa: ANN001, ANN202 - robomimic's factory signature
        if not algo_config.unet.enabled:
            raise NotImplementedError("only the UNet Diffusion Policy exists in robomimic v0.5")
        return ConfiguredUNetDiffusionPolicy, {}

    rm.algo_module.REGISTERED_ALGO_FACTORY_FUNCS["diffusion_policy"] = factory
    rm.dp.ConfiguredUNetDiffusionPolicy = ConfiguredUNetDiffusionPolicy
