"""What a run or a dataset records about how it was made: per-pair seeds, package versions,
the commit, and the machine's facts, which decide whether a stored trial re-simulates to the
same bits.

PhysX (CPU) is deterministic on one machine (``enable_enhanced_determinism``, one fresh scene
per trial) but not across machines, and every contact solve amplifies a last-bit difference
(moving a grasp by 1 um changes the outcome of many trials). Switches of the math paths around
it (``ATEN_CPU_CAPABILITY``, ``MKL_CBWR``, ``OPENBLAS_CORETYPE``, glibc's ``hwcaps`` tunables
for libm's FMA/AVX2 variants, CPU affinity) were measured to change no bit of a trial, and the
objects' CoACD parts are the same bytes, so the difference is in PhysX's own compiled code on
that CPU (libsapien.so uses the approximate ``rcpps``/``rsqrtps`` instructions, whose results
are the CPU's own): nothing a user can pin (docs/reproducibility.md).

So a run records :func:`machine_facts`, and :func:`simulation_fingerprint` reduces them to what
must match for bit-identity: the CPU (vendor, family, model, stepping, the SIMD flags) and the
versions of the simulator stack. ``verify`` compares fingerprints to choose its check.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
from functools import lru_cache
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from ggn_bench import __version__, paths

# instruction-set flags that can change floating-point results (dispatch or approximations)
SIMD_FLAGS = ("sse2", "sse4_1", "sse4_2", "avx", "avx2", "fma", "fma4", "avx512f", "avx512dq",
              "avx512vl", "avx512bw", "avx512er", "amx_tile", "sse4a", "xop")
SIMULATION_PACKAGES = ("sapien", "numpy", "torch", "trimesh", "coacd")


def pair_seed(seed: int, hand: str, obj: str) -> int:
    """A per-(hand, object) seed: results do not depend on grid order or on what else ran."""
    h = hashlib.sha256(f"{seed}|{hand}|{obj}".encode()).digest()
    return int.from_bytes(h[:4], "little")


def package_versions() -> dict[str, str]:
    out = {"ggn-bench": __version__}
    for pkg in ("torch", "sapien", "numpy", "trimesh", "coacd", "yourdfpy", "pandas"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "absent"
    return out


def git_commit() -> str:
    """HEAD of the checkout the package runs from, with ``+dirty`` for uncommitted changes."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(paths.REPO_DIR), *args], capture_output=True,
                              text=True, timeout=5).stdout.strip()
    try:
        head = git("rev-parse", "HEAD")
        return f"{head}+dirty" if head and git("status", "--porcelain", "--untracked-files=no") else head
    except (OSError, subprocess.SubprocessError):
        return ""


def _cpuinfo() -> dict[str, str]:
    """The first processor's block of /proc/cpuinfo (Linux); empty elsewhere."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return {}
    out: dict[str, str] = {}
    for line in text.split("\n\n", 1)[0].splitlines():
        key, sep, value = line.partition(":")
        if sep:
            out[key.strip()] = value.strip()
    return out


def _libc() -> str:
    name, ver = platform.libc_ver()
    return f"{name} {ver}".strip()


@lru_cache(maxsize=1)
def machine_facts() -> dict[str, Any]:
    """The facts recorded in every run's meta.json (``machine``)."""
    info = _cpuinfo()
    flags = set(info.get("flags", "").split())
    packages = {}
    for pkg in SIMULATION_PACKAGES:
        try:
            packages[pkg] = version(pkg)
        except PackageNotFoundError:
            packages[pkg] = "absent"
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "processor": platform.processor(),
        "machine": platform.machine(),
        "cpu_vendor": info.get("vendor_id", ""),
        "cpu_model_name": info.get("model name", ""),
        "cpu_family_model_stepping": "/".join(info.get(k, "?") for k in ("cpu family", "model", "stepping")),
        "cpu_microcode": info.get("microcode", ""),
        "cpu_simd_flags": sorted(f for f in SIMD_FLAGS if f in flags),
        "libc": _libc(),
        "simulation_packages": packages,
        "env": {k: os.environ[k] for k in ("OPENBLAS_CORETYPE", "ATEN_CPU_CAPABILITY", "MKL_CBWR",
                                           "GLIBC_TUNABLES", "OMP_NUM_THREADS") if k in os.environ},
    }


def simulation_fingerprint(facts: dict[str, Any]) -> str | None:
    """A hash of the facts that decide bit-identity, or None when a run recorded too few
    (runs made before they were recorded): such a run is treated as from another machine."""
    needed = ("machine", "cpu_vendor", "cpu_model_name", "cpu_family_model_stepping", "cpu_simd_flags",
              "libc", "simulation_packages")
    if not all(facts.get(k) for k in needed):
        return None
    key = {k: facts[k] for k in needed}
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:12]


def same_machine(recorded: dict[str, Any]) -> bool:
    """Whether a run recorded on ``recorded`` should re-simulate bit-identically here."""
    theirs = simulation_fingerprint(recorded)
    return theirs is not None and theirs == simulation_fingerprint(machine_facts())
