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
# Contact candidates (link frame, m): written by hands/contact_candidates.py; do not edit.
contact_candidates:
  'palm': [[-0.0181, -0.01, 0.0307], [-0.0142, -0.01, 0.0697], [-0.0047, -0.01, 0.0003], [0.0066, -0.01, 0.0583], [0.0113, -0.01, 0.0161], [0.0157, -0.01, 0.0367], [0.0289, -0.01, 0.0022], [0.0292, -0.01, 0.0679]]
  'lfmetacarpal': [[-0.0038, -0.004, 0.0251], [-0.0033, -0.004, 0.055], [-0.0001, -0.004, 0.0376], [0.0039, -0.004, 0.0475]]
  'ffproximal': [[-0.0031, -0.004, 0.0337], [-0.0006, -0.004, 0.0204], [0.0028, -0.004, 0.0051], [0.0039, -0.004, 0.045]]
  'mfproximal': [[-0.0039, -0.004, 0.0324], [-0.0013, -0.004, 0.0183], [0.0035, -0.004, 0.0052], [0.0035, -0.004, 0.045]]
  'rfproximal': [[-0.0039, -0.004, 0.0283], [-0.0024, -0.004, 0.045], [0.0036, -0.004, 0.0135], [0.004, -0.004, 0.0363]]
  'thproximal': [[-0.0036, -0.004, 0.0212], [-0.0018, -0.004, 0.0107], [0.0036, -0.004, 0.0171], [0.0038, -0.004, 0.029]]
  'ffmiddle': [[-0.0039, -0.004, 0.0199], [-0.0001, -0.004, 0.0094], [0.0039, -0.004, 0.0053], [0.0039, -0.004, 0.0171]]
  'mfmiddle': [[-0.0038, -0.004, 0.018], [-0.0037, -0.004, 0.0099], [0.0032, -0.004, 0.0052], [0.0038, -0.004, 0.0139]]
  'rfmiddle': [[-0.004, -0.004, 0.0198], [-0.0039, -0.004, 0.0052], [0.0018, -0.004, 0.0104], [0.0039, -0.004, 0.0182]]
  'lfproximal': [[-0.0037, -0.004, 0.0187], [-0.0033, -0.004, 0.0052], [-0.0031, -0.004, 0.0448], [0.0039, -0.004, 0.0301]]
  'ffdistal': [[-0.006, 0.008, 0.0006], [0.0001, 0.008, 0.0094], [0.0068, 0.008, -0.0049], [0.0094, 0.008, 0.0087]]
  'mfdistal': [[-0.0088, 0.0022, 0.0075], [-0.0076, 0.0022, -0.0066], [0.0022, 0.0022, 0.0062], [0.0072, 0.0022, -0.0068]]
  'rfdistal': [[-0.0084, 0.008, 0.009], [-0.0029, 0.008, -0.0001], [0.009, 0.008, -0.0036], [0.0093, 0.008, 0.0093]]
  'lfmiddle': [[-0.0036, -0.004, 0.0088], [-0.0014, -0.004, 0.0162], [0.0034, -0.004, 0.0054], [0.0035, -0.004, 0.0119]]
  'thmiddle': [[-0.004, -0.004, 0.0087], [-0.004, -0.0036, 0.0234], [-0.004, 0.0034, 0.0135], [-0.004, 0.0039, 0.0215]]
  'lfdistal': [[-0.0083, 0.0022, 0.0072], [-0.002, 0.0022, -0.0052], [0.0084, 0.0022, 0.0076], [0.0086, 0.0022, -0.005]]
  'thdistal': [[-0.0069, 0.01, 0.0074], [-0.0021, 0.01, -0.0027], [0.0089, 0.01, 0.012], [0.0094, 0.01, -0.0027]]
