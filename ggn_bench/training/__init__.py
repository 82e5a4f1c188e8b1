"""The training kit every learned method uses (GraspGraphNet and the baselines alike).

``loop`` (the :class:`~ggn_bench.training.loop.Trainer` skeleton with its hooks), ``state``
(where a run keeps what, committed state folders, resume refusals), ``checkpoint_io`` (atomic
checkpoint files), ``log`` (``log.jsonl`` and its summary), ``rng`` (the global random state),
``device`` (``pick_device``, ``count_parameters``), ``config`` (the shared run settings),
``options`` (the shared ``train`` options) and ``cli`` (the ``ggn-bench train`` group).
Nothing is imported here, so that ``ggn-bench train --help`` loads no torch; see
docs/training.md.
"""
