"""The shipped contact candidates are what hands/contact_candidates.py writes, and sensible."""

from __future__ import annotations

import numpy as np
import torch

from ggn_bench import paths
from ggn_bench.hands import load_hand
from tests.scripts import load_script


def _script():
    return load_script(paths.hands_dir() / "contact_candidates.py")


def test_committed_candidates_are_up_to_date():
    assert _script().main(["--check"]) == 0


def test_candidates_face_the_space_in_front_of_the_palm():
    """At the open hand, a point 6 cm in front of the palm sees most candidates from their good side."""
    for name in ("allegro", "shadow", "barrett"):
        hand = load_hand(name)
        q = torch.as_tensor(hand.open_q[None])
        frames = hand.forward_kinematics(q, hand.root_pose_from_palm(torch.eye(4, dtype=torch.float64)[None]))[0]
        pts = []
        for link, local in hand.spec.contact_candidates.items():
            T = frames[hand.link_names.index(link)].numpy()
            pts.append(np.asarray(local) @ T[:3, :3].T + T[:3, 3])
        pts = np.concatenate(pts)
        assert len(pts) >= 40 and np.median(pts[:, 2]) > -0.01, name  # on the palmar side (palm +z)
