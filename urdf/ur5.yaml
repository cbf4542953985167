# UR5 (CB3), standard DH.
# Source: Universal Robots, "DH parameters for calculations of kinematics and dynamics"
# (UR5 row): d1 0.089159, a2 -0.425, a3 -0.39225, d4 0.10915, d5 0.09465, d6 0.0823 m;
# alpha pi/2, 0, 0, pi/2, -pi/2, 0.
# Link masses [kg]: the same UR article.
# Limits: UR5 (CB3) technical specifications: +-360 deg and 180 deg/s on every joint; the elbow
# is kept to +-180 deg as for the UR5e. Acceleration and jerk: working values chosen here
# (UR publishes none).
name: ur5
convention: standard
units: {length: m, angle: deg}
joints:
  - {d: 0.089159, a: 0.0,      alpha: 90,  theta_offset: 0, limits: [-360, 360], max_velocity: 180, max_acceleration: 400, max_jerk: 4000, mass: 3.7}
  - {d: 0.0,      a: -0.425,   alpha: 0,   theta_offset: 0, limits: [-360, 360], max_velocity: 180, max_acceleration: 400, max_jerk: 4000, mass: 8.393}
  - {d: 0.0,      a: -0.39225, alpha: 0,   theta_offset: 0, limits: [-180, 180], max_velocity: 180, max_acceleration: 400, max_jerk: 4000, mass: 2.33}
  - {d: 0.10915,  a: 0.0,      alpha: 90,  theta_offset: 0, limits: [-360, 360], max_velocity: 180, max_acceleration: 400, max_jerk: 4000, mass: 1.219}
  - {d: 0.09465,  a: 0.0,      alpha: -90, theta_offset: 0, limits: [-360, 360], max_velocity: 180, max_acceleration: 400, max_jerk: 4000, mass: 1.219}
  - {d: 0.0823,   a: 0.0,      alpha: 0,   theta_offset: 0, limits: [-360, 360], max_velocity: 180, max_acceleration: 400, max_jerk: 4000, mass: 0.1879}
tool: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
