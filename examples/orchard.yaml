# A hand-written orchard scene: a UR5e on the ground (its base frame B: z up; the ground
# plane 6 cm below the base, as the rounded end of the spec's link-1 capsule reaches 5.5 cm
# below it), an apple tree 0.85 m ahead (trunk and three branches), five apples and a bin
# behind the arm. Units: metres, radians (DESIGN.md's scene format; README "Picking").
name: example-orchard
obstacles:
  - {name: ground, type: plane, normal: [0, 0, 1], offset: -0.06}
  - {name: trunk, type: cylinder, radius: 0.07, length: 2.0, xyz: [0.85, 0.0, 1.0]}
  - {name: branch_low, type: capsule, from: [0.85, 0.0, 0.50], to: [0.50, 0.38, 0.62], radius: 0.02}
  - {name: branch_mid, type: capsule, from: [0.85, 0.0, 0.72], to: [0.55, -0.38, 0.82], radius: 0.02}
  - {name: branch_top, type: capsule, from: [0.85, 0.0, 0.95], to: [0.52, 0.12, 1.02], radius: 0.018}
  - {name: bin, type: box, size: [0.30, 0.30, 0.20], xyz: [-0.50, 0.0, 0.10]}
fruits:
  - {id: apple1, kind: apple, center: [0.55, 0.30, 0.52], radius: 0.04, maturity: 0.9}
  - {id: apple2, kind: apple, center: [0.58, -0.30, 0.70], radius: 0.042, maturity: 0.85}
  - {id: apple3, kind: apple, center: [0.48, 0.08, 0.88], radius: 0.038, maturity: 0.95}
  - {id: apple4, kind: apple, center: [0.45, -0.15, 0.42], radius: 0.04, maturity: 0.8}
  - {id: apple5, kind: apple, center: [0.60, 0.15, 0.32], radius: 0.037, maturity: 0.9}
home: [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
bin: {xyz: [-0.50, 0.0, 0.60], rpy: [3.14159265, 0.0, 0.0]}
