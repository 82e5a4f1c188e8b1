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
# Contact candidates (link frame, m): written by hands/contact_candidates.py; do not edit.
contact_candidates:
  'bh_base_link': [[-0.0435, 0.0261, 0.06], [-0.0421, -0.0258, 0.06], [-0.0172, 0.0009, 0.06], [-0.0007, -0.0334, 0.0565], [0.0135, 0.0198, 0.06], [0.016, -0.0086, 0.06], [0.0408, -0.0264, 0.06], [0.044, 0.006, 0.06]]
  'bh_finger_31_link': [[-0.0611, -0.0117, 0.043], [-0.0611, 0.0113, 0.043], [-0.0474, -0.0045, 0.043], [-0.0359, 0.0111, 0.043]]
  'bh_finger_11_link': [[-0.0649, 0.011, 0.0489], [-0.0636, -0.0104, 0.0489], [-0.0454, 0.0077, 0.0489], [-0.0379, -0.0123, 0.0489]]
  'bh_finger_21_link': [[-0.065, -0.0089, 0.0489], [-0.058, 0.0115, 0.0489], [-0.0492, -0.0102, 0.0489], [-0.0357, 0.0008, 0.0489]]
  'bh_finger_32_link': [[-0.0788, 0.0148, -0.0085], [-0.0354, 0.015, 0.0039], [-0.0105, 0.0125, 0.0103], [0.0066, 0.0105, -0.0091]]
  'bh_finger_12_link': [[-0.0784, 0.0148, -0.0092], [-0.0387, 0.015, 0.01], [-0.018, 0.0125, -0.0048], [0.0071, 0.0102, -0.0031]]
  'bh_finger_22_link': [[-0.0791, 0.0148, -0.0032], [-0.0355, 0.015, 0.0034], [-0.0112, 0.0125, 0.0111], [0.007, 0.0102, -0.005]]
  'bh_finger_33_link': [[-0.0403, 0.0426, -0.002], [-0.0402, 0.0426, -0.0108], [-0.0363, 0.0466, 0.0057], [-0.0313, 0.0417, -0.0034]]
  'bh_finger_13_link': [[-0.0407, 0.0422, 0.0031], [-0.0362, 0.0466, -0.0069], [-0.032, 0.0423, 0.012], [-0.0313, 0.0417, 0.0022]]
  'bh_finger_23_link': [[-0.0412, 0.0417, 0.0003], [-0.0401, 0.0428, 0.0118], [-0.0363, 0.0465, -0.0071], [-0.0315, 0.0419, 0.0033]]
