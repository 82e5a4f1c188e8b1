"""The README's two setup commands are exactly what CI runs (a missing step fails CI)."""

from __future__ import annotations

import re

from ggn_bench.paths import REPO_DIR


def test_ci_runs_the_readme_commands():
    readme = (REPO_DIR / "README.md").read_text()
    quick = readme.split("## Quick start", 1)[1]
    blocks = re.findall(r"```bash\n(.*?)\n```", quick, flags=re.S)[:2]
    assert len(blocks) == 2 and all("\n" not in b for b in blocks), blocks
    ci = (REPO_DIR / ".ci" / "run").read_text().splitlines()
    for command in blocks:
        assert command in ci, f"README command not run verbatim by .ci/run: {command}"
