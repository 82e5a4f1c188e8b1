"""Running the benchmark: the (method, hand, object) grid, its resumable executor, verification
of stored trials, and the provenance every run and dataset records.
"""
