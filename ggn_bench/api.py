"""The one module a method author imports: everything a grasp generator and its trainer may use.

GraspGraphNet and the baselines import ggn-bench's names from here only (a test holds them to
it), so this list is the declared surface of a method, and what is not here is internal and may
change. Imports are lazy (PEP 562): ``from ggn_bench.api import TrainOptions`` in a trainer's
command module loads no torch, since the CLI mounts every trainer at start-up.

Start a new method from ``baselines/_template/`` (its README says how).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ggn_bench.lazy import lazy_exports

# name -> "module" or "module:attribute" (when the name here differs from the module's)
_WHERE: dict[str, str] = {
    # the generator protocol and what it returns
    "Generator": "ggn_bench.generators.base", "GeneratorBase": "ggn_bench.generators.base",
    "GraspObject": "ggn_bench.generators.base", "torch_threads": "ggn_bench.generators.base",
    "GraspBatch": "ggn_bench.generators.grasp",
    # the learned-generator base: bounded caches, content keys, thread pinning
    "LearnedGenerator": "ggn_bench.generators.learned", "BoundedCache": "ggn_bench.generators.learned",
    "object_key": "ggn_bench.generators.learned", "hand_key": "ggn_bench.generators.learned",
    "MAX_CACHED_OBJECTS": "ggn_bench.generators.learned",
    # hands and their kinematics
    "HandModel": "ggn_bench.hands.model", "Chain": "ggn_bench.hands.chain", "build_chain": "ggn_bench.hands.chain",
    "JOINT_TYPES": "ggn_bench.hands.chain",
    # geometry, contact, files, errors, settings
    "matrix_to_pose": "ggn_bench.geometry", "pose_to_matrix": "ggn_bench.geometry",
    "axis_angle_to_matrix": "ggn_bench.geometry", "matrix_to_rot6d": "ggn_bench.geometry",
    "rot6d_to_matrix": "ggn_bench.geometry",
    "SDFQuery": "ggn_bench.contact.sdf", "compute_sdf": "ggn_bench.contact.sdf", "load_sdf": "ggn_bench.contact.sdf",
    "ContactRefiner": "ggn_bench.contact.refine",
    "atomic_write": "ggn_bench.fileio", "file_sha256": "ggn_bench.fileio", "cache_dir": "ggn_bench.paths",
    "GGNError": "ggn_bench.errors", "lazy_exports": "ggn_bench.lazy",
    "Range": "ggn_bench.ranges", "number_option": "ggn_bench.ranges", "COUNT": "ggn_bench.ranges",
    "STEPS": "ggn_bench.ranges", "FRACTION": "ggn_bench.ranges", "POSITIVE": "ggn_bench.ranges",
    # training data
    "TrainingSet": "ggn_bench.data.training_set", "PairGrasps": "ggn_bench.data.training_set",
    "split_objects": "ggn_bench.data.training_set",
    # the training kit (docs/training.md)
    "RunConfig": "ggn_bench.training.config", "RESUME_FREE": "ggn_bench.training.config",
    "comma_list": "ggn_bench.training.config",
    "TrainingLoop": "ggn_bench.training.loop:Trainer", "TrainResult": "ggn_bench.training.loop",
    "TrainOptions": "ggn_bench.training.options", "train_options": "ggn_bench.training.options",
    "progress_lines": "ggn_bench.training.console", "run_and_report": "ggn_bench.training.console",
    "pick_device": "ggn_bench.training.device", "count_parameters": "ggn_bench.training.device",
    "read_log": "ggn_bench.training.log", "loss_summary": "ggn_bench.training.log",
    "validation_summary": "ggn_bench.training.log",
    "CheckpointFormat": "ggn_bench.training.checkpoint_io", "CheckpointInfo": "ggn_bench.training.checkpoint_io",
    "UpstreamFile": "ggn_bench.training.checkpoint_io", "bare_state_dict": "ggn_bench.training.checkpoint_io",
    "checkpoint_or_shipped": "ggn_bench.training.checkpoint_io", "config_from_doc": "ggn_bench.training.checkpoint_io",
    "weight_problems": "ggn_bench.training.checkpoint_io", "SHIP_LIMIT_BYTES": "ggn_bench.training.state",
}

__all__, __getattr__, __dir__ = lazy_exports(__name__, _WHERE, hint=" (the method surface is ggn_bench.api.__all__)")


if TYPE_CHECKING:  # for type checkers and editors; at run time the names load on first use
    pass
