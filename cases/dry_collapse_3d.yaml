# 3D counterpart of dry_collapse_2d: aluminium spheres (d = 1 cm, rho = 2700 kg/m^3, E = 69 GPa,
# nu = 0.3, mu = 0.45) in 3 vertical hexagonal layers (6-5-6-5-6-5 per layer, 99 spheres) between
# front and back walls 3 cm apart, against the left wall of a 26 cm tank, released by lifting a
# plate at 1 m/s.  The same damping and wall choices as the 2D scene.
name: dry_collapse_3d
dim: 3
domain: {min: [-0.01, -0.01, -0.01], max: [0.27, 0.04, 0.2]}
time: {end: 0.5}
dem: {dt: auto, dt_factor: 0.9}
dem_particles:
  - name: spheres
    arrangement: hex
    min: [0.0, 0.0, 0.0]
    max: [0.06, 0.03, 0.055]
    radius: 0.005
    density: 2700.0
    youngs_modulus: 69.0e9
    poisson: 0.3
    friction: 0.45
    damping_normal: 0.2
    damping_shear: 0.2
dem_walls:
  - {name: floor, type: plane, point: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0], friction: 0.45}
  - {name: left, type: plane, point: [0.0, 0.0, 0.0], normal: [1.0, 0.0, 0.0], friction: 0.45}
  - {name: right, type: plane, point: [0.26, 0.0, 0.0], normal: [1.0, 0.0, 0.0], friction: 0.45}
  - {name: front, type: plane, point: [0.0, 0.0, 0.0], normal: [0.0, 1.0, 0.0], friction: 0.45}
  - {name: back, type: plane, point: [0.0, 0.03, 0.0], normal: [0.0, 1.0, 0.0], friction: 0.45}
  - name: plate
    type: rectangle
    centre: [0.06, 0.015, 0.04]
    axis1: [0.0, 0.0, 1.0]
    axis2: [0.0, 1.0, 0.0]
    half_lengths: [0.04, 0.015]
    friction: 0.45
    motion: {type: linear, velocity: [0.0, 0.0, 1.0]}
output: {every: 0.01, checkpoint_every: 0.1, snapshots: [0.0, 0.1, 0.3, 0.5], series_every: 0.001}
report: {type: granular_collapse, monotonic_from: 0.06}   # the plate clears the stack at 0.053 s
