name: leap
description: LEAP Hand, right (16 DoF)
source: ggn-bench description from published kinematics (LEAP Hand, MIT), primitive collision
urdf: leap.urdf
root_link: palm_lower
# Canonical palm frame in palm_lower: +z = palm normal (palm_lower -z), +x = towards the middle
# finger (palm_lower +x); origin on the palm's inner face.
palm_frame:
  xyz: [-0.04, -0.03, -0.035]
  rpy: [3.141592653589793, 0.0, 0.0]
fingers:
  - {id: F1, name: index, root_joint: '1', tip_link: index_tip_head, tip_point: [0, 0, 0]}
  - {id: F2, name: middle, root_joint: '5', tip_link: middle_tip_head, tip_point: [0, 0, 0]}
  - {id: F3, name: ring, root_joint: '9', tip_link: ring_tip_head, tip_point: [0, 0, 0]}
  - {id: F4, name: thumb, root_joint: '12', tip_link: thumb_tip_head, tip_point: [0, 0, 0]}
abduction_joints: ['13']
# Link directions measured from the kinematics: the child link's origin-to-next-origin vector
# with its component along the joint axis removed.
squeeze_link_dir:
  default: [0, -1, 0]
  overrides:
    '0': [0.7239, 0.6902, 0]
    '4': [0.7239, 0.6902, 0]
    '8': [0.7239, 0.6902, 0]
    '1': [-0.3050, 0.9524, 0]
    '5': [-0.3050, 0.9524, 0]
    '9': [-0.3050, 0.9524, 0]
    '12': [0, 1, 0]
    '13': [0, 1, 0]
    '14': [0, 1, 0]
excluded_links: []
open_q: {}
ablations: []
reference:
  urdf: leap_hand/leap_hand_right.urdf
  root_link: palm_lower
