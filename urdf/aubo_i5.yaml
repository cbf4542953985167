# AUBO i5, modified (Craig) DH: each row holds alpha_{i-1}, a_{i-1}, d_i, theta offset_i.
# Source: AUBO i5 DH table as used by the apple-picking study this project starts from (an AUBO
# 6-DOF arm, modified DH): alpha_{i-1} 0, 90, 0, 0, -90, 90 deg; a_{i-1} 0, 0, 0.408, 0.376, 0,
# 0 m; d 0.0985, 0, 0, 0.1215, 0.1025, 0.094 m; offsets 0, 90, 0, -90, 0, 0 deg.
# Limits: AUBO i5 specifications: +-175 deg on every joint; 3.14 rad/s (179.9087 deg/s) on
# J1-J3 and 2.6 rad/s (148.9690 deg/s) on J4-J6. Acceleration and jerk: working values chosen here.
name: aubo_i5
convention: modified
units: {length: m, angle: deg}
joints:
  - {d: 0.0985, a: 0.0,   alpha: 0,   theta_offset: 0,   limits: [-175, 175], max_velocity: 179.9087, max_acceleration: 400, max_jerk: 4000}
  - {d: 0.0,    a: 0.0,   alpha: 90,  theta_offset: 90,  limits: [-175, 175], max_velocity: 179.9087, max_acceleration: 400, max_jerk: 4000}
  - {d: 0.0,    a: 0.408, alpha: 0,   theta_offset: 0,   limits: [-175, 175], max_velocity: 179.9087, max_acceleration: 400, max_jerk: 4000}
  - {d: 0.1215, a: 0.376, alpha: 0,   theta_offset: -90, limits: [-175, 175], max_velocity: 148.9690, max_acceleration: 400, max_jerk: 4000}
  - {d: 0.1025, a: 0.0,   alpha: -90, theta_offset: 0,   limits: [-175, 175], max_velocity: 148.9690, max_acceleration: 400, max_jerk: 4000}
  - {d: 0.094,  a: 0.0,   alpha: 90,  theta_offset: 0,   limits: [-175, 175], max_velocity: 148.9690, max_acceleration: 400, max_jerk: 4000}
tool: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
