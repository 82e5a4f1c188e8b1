"""GenDexGrasp (arXiv 2210.00722): a hand-agnostic contact-map CVAE and a particle search, re-implemented.

``network`` is the CMap-CVAE (PointNet, latent 128), ``losses`` its objective and KL schedule,
``contact_map`` the aligned-distance contact map with chunked (bounded-memory) pair searches,
``data`` / ``train`` / ``checkpoint`` train it on contact maps of the project's training grasps
(``ggn-bench train gendexgrasp``, from ``cli``), ``upstream`` loads upstream's released state
dict, ``search`` fits hand poses to a map (Adam on 32 particles, the grasps of a call in one
batch; ``config.SearchConfig``: upstream's exact search or the CPU one) and ``generator`` is the
``gendexgrasp`` method.  See docs/baselines.md (GenDexGrasp) for the method, the sources cited
throughout and every deviation.

The names below load on first use, so that importing ``baselines.gendexgrasp.cli`` (mounted in
the ``ggn-bench train`` group) does not import torch.
"""

from __future__ import annotations

from ggn_bench.api import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "GenDexConfig": ".config", "cpu_budget": ".config", "upstream": ".config",
    "PointNetCVAE": ".network", "build_model": ".network", "cvae_loss": ".losses", "kld_weight": ".losses",
    "HandPoints": ".contact_map", "contact_values": ".contact_map", "particle_search": ".search",
    "load_upstream_state_dict": ".upstream", "GenDexGraspGenerator": ".generator", "GenDexTrainer": ".train",
    "GenDexTrainConfig": ".config", "SearchConfig": ".config", "fast_search": ".config", "exact_search": ".config",
    "search_batch": ".search",
})
