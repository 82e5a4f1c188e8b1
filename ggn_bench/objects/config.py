"""Where the user's object datasets live: command-line option > environment > config file.

Nothing is guessed: the benchmark's real-data sets only run on directories the user named, so
a result can always be traced to the data it was computed on.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import yaml

from ggn_bench.errors import ObjectError

GSO_ENV = "GGN_GSO_DIR"
CMAP_ENV = "GGN_CMAP_DIR"
CONFIG_ENV = "GGN_BENCH_CONFIG"


def config_path() -> Path:
    """The config file: ``$GGN_BENCH_CONFIG``, else ``$XDG_CONFIG_HOME/ggn-bench/config.yaml``."""
    env = os.environ.get(CONFIG_ENV)
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config"
    return Path(base) / "ggn-bench" / "config.yaml"


def _config_objects_section() -> dict:
    path = config_path()
    if not path.is_file():
        return {}
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ObjectError(f"{path}: cannot read config file ({exc})".replace("\n", " ")) from exc
    section = data.get("objects", {}) if isinstance(data, dict) else None
    if not isinstance(section, dict):
        raise ObjectError(f"{path}: 'objects' must be a mapping with gso_dir / cmap_dir")
    return section


@dataclass(frozen=True)
class ObjectDirs:
    """Dataset directories (``None`` = not configured). Picklable, so workers get the same view."""

    gso: Path | None = None
    cmap: Path | None = None

    @classmethod
    def discover(
        cls, gso_dir: str | Path | None = None, cmap_dir: str | Path | None = None
    ) -> ObjectDirs:
        """Resolve each directory from the explicit argument, then the environment, then the config."""
        section: dict | None = None

        def pick(explicit, env: str, key: str) -> Path | None:
            nonlocal section
            value = explicit or os.environ.get(env)
            origin = "--" + key.replace("_", "-") if explicit else env
            if not value:
                section = _config_objects_section() if section is None else section
                value, origin = section.get(key), f"{config_path()}: objects.{key}"
            if not value:
                return None
            path = Path(value).expanduser()
            if not path.is_dir():
                raise ObjectError(f"{path}: not a directory (from {origin})")
            return path.resolve()

        return cls(gso=pick(gso_dir, GSO_ENV, "gso_dir"), cmap=pick(cmap_dir, CMAP_ENV, "cmap_dir"))
