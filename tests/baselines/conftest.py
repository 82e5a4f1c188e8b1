"""Shared by the baseline tests: torch at one thread, so results and timings match a grid
worker's (one thread per process) whatever the machine's core count."""

from __future__ import annotations

import pytest
import torch


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)
