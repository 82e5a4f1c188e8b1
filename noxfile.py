"""Developer sessions: ``nox -s tests``, ``nox -s lint``, ``nox -s bench``."""

from __future__ import annotations

import nox

nox.options.sessions = ["lint", "tests"]
nox.options.reuse_existing_virtualenvs = True


def _install(session: nox.Session) -> None:
    # torch is pinned in pyproject.toml to a range the CPU wheel satisfies.
    session.install("-e", ".[dev]")


@nox.session
def tests(session: nox.Session) -> None:
    """The test suite (the README's test command)."""
    _install(session)
    session.run("python", "-m", "pytest", "-q", *session.posargs)


@nox.session
def lint(session: nox.Session) -> None:
    """ruff check (style, imports, bugbear, pyupgrade)."""
    session.install("ruff>=0.5")
    session.run("ruff", "check", "ggn_bench", "tests", "hands", "baselines", "scripts", "noxfile.py")


@nox.session
def bench(session: nox.Session) -> None:
    """Benchmarks (pytest-benchmark): FK, simulation throughput, generators."""
    _install(session)
    session.run(
        "python", "-m", "pytest", "tests/benchmarks", "--benchmark-enable", "--benchmark-only",
        "--benchmark-columns=min,median,mean,ops", "--benchmark-sort=name", *session.posargs,
    )
