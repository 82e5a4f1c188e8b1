"""Grasp-quality metrics beside simulated success (docs/metrics.md).

Per grasp, from the grasp as generated: the Ferrari-Canny Q1, the DFC energy, a QP
force-closure residual, contact count and distance, and self-penetration. Per set of trials:
ROC curves and AUCs of each metric against simulated success, and the DexGraspBench-style
diversity (cumulative PCA variance).

The package sits below the runner and the report in the data flow: it may use hands, objects,
contact and the results store, never bench, report or the CLI. The modules the report reads
(``roc``, ``spread``, ``columns``) import neither torch nor trimesh; this file imports nothing.
"""
