name: shadow
description: Shadow Dexterous Hand, 22 DoF (rooted at the palm; the two wrist joints are left out)
source: ggn-bench description from published kinematics (sr_grasp_description, as used by GenDexGrasp / DRO-Grasp), primitive collision
urdf: shadow.urdf
root_link: palm
# The wrist joints WRJ2/WRJ1 are redundant with the 6-DoF palm pose that every grasp already
# carries, and the squeeze controller never moves them; rooting at the palm drops them.
# Canonical palm frame in `palm`: +z = palm normal (palm -y, the side the fingers flex to),
# +x = towards the middle finger (palm +z).
palm_frame:
  xyz: [0.0, -0.01, 0.05]
  rpy: [1.5707963267948966, -1.5707963267948966, 0.0]
# F1..F5: first, middle, ring, little finger, thumb. The thumb (F5) is never removed.
fingers:
  - {id: F1, name: first, root_joint: FFJ4, tip_link: fftip, tip_point: [0, 0, 0]}
  - {id: F2, name: middle, root_joint: MFJ4, tip_link: mftip, tip_point: [0, 0, 0]}
  - {id: F3, name: ring, root_joint: RFJ4, tip_link: rftip, tip_point: [0, 0, 0]}
  - {id: F4, name: little, root_joint: LFJ5, tip_link: lftip, tip_point: [0, 0, 0]}
  - {id: F5, name: thumb, root_joint: THJ5, tip_link: thtip, tip_point: [0, 0, 0]}
# The published protocol excludes only WRJ2/WRJ1 for Shadow, which this model does not have.
abduction_joints: []
squeeze_link_dir:
  default: [0, 0, 1]
  overrides: {THJ5: [1, 0, 0]}
excluded_links: []
open_q: {}
ablations: [F1, F2, F3, F4]
reference:
  urdf: sr_grasp_description/urdf/shadowhand.urdf
  root_link: palm
