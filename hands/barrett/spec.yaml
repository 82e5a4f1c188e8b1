name: barrett
description: Barrett BH-282 (4 actuated DoF - spread + 3 fingers; 4 coupled joints via mimic)
source: ggn-bench description from published kinematics (RobotnikAutomation barrett_hand_common, as used by GenDexGrasp / DRO-Grasp), primitive collision
urdf: barrett.urdf
root_link: bh_base_link
# Canonical palm frame: origin at the centre of the palm plate's top face, +z = palm normal
# (bh_base_link +z), +x = towards the fixed finger F3 (bh_base_link +y), the one that opposes F1/F2.
palm_frame:
  xyz: [0.0, 0.0, 0.06]
  rpy: [0.0, 0.0, 1.5707963267948966]
fingers:
  - {id: F1, name: finger1, root_joint: bh_j11_joint, tip_link: bh_finger_13_link, tip_point: [-0.047, 0.0, 0.0]}
  - {id: F2, name: finger2, root_joint: bh_j21_joint, tip_link: bh_finger_23_link, tip_point: [-0.047, 0.0, 0.0]}
  - {id: F3, name: finger3 (thumb), root_joint: bh_j31_joint, tip_link: bh_finger_33_link, tip_point: [-0.047, 0.0, 0.0]}
abduction_joints: [bh_j11_joint, bh_j21_joint]
squeeze_link_dir:
  default: [-1, 0, 0]
  overrides: {}
excluded_links: []
open_q: {}
ablations: []
reference:
  urdf: barrett_adagrasp/model.urdf
  root_link: bh_base_link
