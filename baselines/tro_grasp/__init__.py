"""TRO-Grasp (T(R,O) Grasp, arXiv 2510.12724): graph diffusion over link poses, re-implemented.

A frozen PointNet++ VQ-VAE turns the object cloud into 25 patch nodes; link nodes carry BPS
link embeddings; ``GraphDenoiser`` (six attention graph layers, edges rebuilt from the noisy
poses at every step) predicts the DDPM noise on each link's [translation, rotation vector];
a low-noise DDIM sampler draws link poses and a Levenberg-Marquardt IK fits joints to the link
origins.  ``train`` (``ggn-bench train tro_grasp``, from ``cli``) pretrains the VQ-VAE (upstream's
weights are not published) and then the diffusion model; ``generator`` is the ``tro_grasp``
method.  Sizes live in ``TROConfig`` (upstream) and ``cpu_budget()`` (reduced, deviations
flagged).  See docs/baselines.md for the use, the files and every deviation.

The names below load on first use, so that importing ``baselines.tro_grasp.cli`` (mounted in
the ``ggn-bench train`` group) does not import torch.
"""

from __future__ import annotations

from ggn_bench.api import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "TROConfig": ".config", "cpu_budget": ".config", "full": ".config",
    "TROGraspNet": ".network", "build_model": ".network", "count_parameters": ".network",
    "VQVAE": ".vqvae", "training_loss": ".diffusion", "sample": ".diffusion", "ddim_step": ".diffusion",
    "load_upstream_state_dict": ".upstream", "load_model": ".checkpoint",
    "TROGraspGenerator": ".generator", "TROTrainer": ".train", "TROTrainConfig": ".config",
})
