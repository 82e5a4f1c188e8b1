name: allegro
description: Wonik Allegro Hand v4, right hand (16 DoF)
source: ggn-bench description from published kinematics (Wonik Robotics, BSD), primitive collision
urdf: allegro.urdf
root_link: base_link
# Canonical palm frame in base_link: origin on the palm surface centre, +z = palm normal
# (base_link +x, the side the fingers close towards), +x = towards the middle finger (base_link +z).
palm_frame:
  xyz: [0.0111, 0.0, -0.045]
  rpy: [3.141592653589793, -1.5707963267948966, 0.0]
# F1..F4 in the order of the Allegro joint numbering; the thumb is F4 and is never removed.
fingers:
  - {id: F1, name: index, root_joint: joint_0.0, tip_link: link_3.0_tip, tip_point: [0, 0, 0]}
  - {id: F2, name: middle, root_joint: joint_4.0, tip_link: link_7.0_tip, tip_point: [0, 0, 0]}
  - {id: F3, name: ring, root_joint: joint_8.0, tip_link: link_11.0_tip, tip_point: [0, 0, 0]}
  - {id: F4, name: thumb, root_joint: joint_12.0, tip_link: link_15.0_tip, tip_point: [0, 0, 0]}
abduction_joints: [joint_0.0, joint_4.0, joint_8.0, joint_13.0]
squeeze_link_dir:
  default: [0, 0, 1]
  overrides: {}
excluded_links: []
open_q: {}
ablations: [F1, F2, F3]
reference:
  urdf: allegro_hand_description/allegro_hand_description_right.urdf
  root_link: base_link
