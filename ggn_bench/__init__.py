"""ggn-bench: a reproducible benchmark for multi-embodiment dexterous grasp generation."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ggn-bench")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
