"""A new method's starting point: copy this folder, rename it, and fill in ``generator.py``.

See README.md in this folder. The package imports ggn-bench only through ``ggn_bench.api``.
"""
