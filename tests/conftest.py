"""Test-wide fixtures: isolated cache/hand folders, and the reference data when present."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ggn_bench import paths


@pytest.fixture(autouse=True, scope="session")
def _isolated_dirs(tmp_path_factory: pytest.TempPathFactory):
    """Never write into the user's cache or the checkout's hands/generated during tests."""
    root = tmp_path_factory.mktemp("ggn-home")
    old = {k: os.environ.get(k)
           for k in ("GGN_BENCH_CACHE", "GGN_BENCH_HANDS", "GGN_BENCH_GENERATED_HANDS", "GGN_HAND_SOURCE")}
    os.environ["GGN_BENCH_CACHE"] = str(root / "cache")
    os.environ["GGN_BENCH_HANDS"] = str(root / "user-hands")
    os.environ["GGN_BENCH_GENERATED_HANDS"] = str(root / "generated-hands")
    # GGN_HAND_SOURCE is kept: running the suite with it set checks the reference models.
    yield root
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """../shared/data (or GGN_SHARED_DATA); tests that need it skip with the reason."""
    d = paths.shared_data_dir()
    if d is None and os.environ.get("GGN_REQUIRE_SHARED_DATA"):
        pytest.fail("GGN_REQUIRE_SHARED_DATA is set but the reference data was not found")
    if d is None:
        pytest.skip("reference data not found: set GGN_SHARED_DATA or place it at ../shared/data")
    return d


@pytest.fixture(scope="session")
def reference_hands(shared_data: Path) -> Path:
    d = shared_data / "hands"
    if not d.is_dir():
        pytest.skip(f"reference hands not found in {d}")
    return d
