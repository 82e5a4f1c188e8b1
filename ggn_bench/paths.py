"""Where things live: shipped assets, the on-disk cache, user hands and the reference data.

Every location can be moved with an environment variable so that a cluster user can point
the cache at scratch space and CI can point at the reference data explicitly.
"""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
# Editable installs and source checkouts: the repository root holds hands/ and objects/.
REPO_DIR = PACKAGE_DIR.parent


def _asset_dir(name: str) -> Path:
    """The shipped ``hands/`` or ``objects/`` folder (repository root, else inside the wheel)."""
    repo = REPO_DIR / name
    if repo.is_dir():
        return repo
    return PACKAGE_DIR / "_data" / name


def hands_dir() -> Path:
    """Shipped hand descriptions (one folder per base hand)."""
    return _asset_dir("hands")


def objects_manifest_dir() -> Path:
    """Shipped object-set manifests."""
    return _asset_dir("objects")


def cache_dir() -> Path:
    """Root of the content-addressed cache (``GGN_BENCH_CACHE``, default ``~/.cache/ggn-bench``)."""
    env = os.environ.get("GGN_BENCH_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "ggn-bench"


def user_hands_dir() -> Path:
    """Hands registered by the user with ``ggn-bench hands add`` (``GGN_BENCH_HANDS``)."""
    env = os.environ.get("GGN_BENCH_HANDS")
    return Path(env).expanduser() if env else cache_dir().parent / "ggn-bench-hands"


def generated_hands_dir() -> Path:
    """Where finger-ablated variants are written: ``hands/generated/`` in a checkout, else the cache."""
    env = os.environ.get("GGN_BENCH_GENERATED_HANDS")
    if env:
        return Path(env).expanduser()
    shipped = hands_dir()
    if shipped == REPO_DIR / "hands" and os.access(shipped, os.W_OK):
        return shipped / "generated"
    return cache_dir() / "hands" / "generated"


def shared_data_dir() -> Path | None:
    """The reference assets used by development tests and CI (``GGN_SHARED_DATA``), if present."""
    env = os.environ.get("GGN_SHARED_DATA")
    candidates = [Path(env).expanduser()] if env else [REPO_DIR.parent / "shared" / "data"]
    for c in candidates:
        if c.is_dir():
            return c.resolve()
    return None
