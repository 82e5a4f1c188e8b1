"""Benchmark objects: named sets, dataset loaders, the processing pipeline and its cache.

asset = load_object("proc40/mug", preset="fast")   # builds and caches on first use
names = resolve_object_set("bench40")               # or "proc40", a comma list, a mesh path
"""

from ggn_bench.objects.asset import DEFAULT_DENSITY, ObjectAsset, load_object, object_args
from ggn_bench.objects.build import BuildResult, build_objects
from ggn_bench.objects.config import ObjectDirs
from ggn_bench.objects.process import PRESETS, PipelineParams
from ggn_bench.objects.sets import object_sets, resolve_object_set
from ggn_bench.objects.sources import resolve_source

__all__ = [
    "DEFAULT_DENSITY",
    "PRESETS",
    "BuildResult",
    "ObjectDirs",
    "ObjectAsset",
    "PipelineParams",
    "build_objects",
    "load_object",
    "object_args",
    "object_sets",
    "resolve_object_set",
    "resolve_source",
]
