"""Hand-object contact geometry: the object SDF, penetration depth, the protocol's squeeze
targets, finger settling and the optional post-refinement.

Depends only on hands, objects and geometry, so that the simulator, the generators, data
synthesis and GraspGraphNet share one implementation of each.
"""
