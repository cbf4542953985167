# UR5e (Universal Robots e-Series), standard DH.
# Source: Universal Robots, "DH parameters for calculations of kinematics and dynamics"
# (universal-robots.com support article, UR5e row): d1 0.1625, a2 -0.425, a3 -0.3922,
# d4 0.1333, d5 0.0997, d6 0.0996 m; alpha pi/2, 0, 0, pi/2, -pi/2, 0.
# Limits: UR5e technical specifications: +-360 deg on every joint and 180 deg/s; the elbow is
# kept to +-180 deg (its cable and the forearm hitting the upper arm make more useless).
# Link masses [kg]: the same UR article.
# UR publishes no joint acceleration or jerk limit: 400 deg/s^2 and 4000 deg/s^3 are working
# values chosen here (well inside what the controller accepts for movej).
name: ur5e
convention: standard
units: {length: m, angle: deg}
joints:
  - {d: 0.1625, a: 0.0,     alpha: 90,  theta_offset: 0, limits: [-360, 360], max_velocity: 180, max_acceleration: 400, max_jerk: 4000, mass: 3.761}
  - {d: 0.0,    a: -0.425,  alpha: 0,   theta_offset: 0, limits: [-360, 360], max_velocity: 180, max_acceleration: 400, max_jerk: 4000, mass: 8.058}
  - {d: 0.0,    a: -0.3922, alpha: 0,   theta_offset: 0, limits: [-180, 180], max_velocity: 180, max_acceleration: 400, max_jerk: 4000, mass: 2.846}
  - {d: 0.1333, a: 0.0,     alpha: 90,  theta_offset: 0, limits: [-360, 360], max_velocity: 180, max_acceleration: 400, max_jerk: 4000, mass: 1.37}
  - {d: 0.0997, a: 0.0,     alpha: -90, theta_offset: 0, limits: [-360, 360], max_velocity: 180, max_acceleration: 400, max_jerk: 4000, mass: 1.3}
  - {d: 0.0996, a: 0.0,     alpha: 0,   theta_offset: 0, limits: [-360, 360], max_velocity: 180, max_acceleration: 400, max_jerk: 4000, mass: 0.365}
tool: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
