# Dry granular collapse (PAPER.md §7; Zhang et al. 2009, J. Comput. Phys. 228): 33 aluminium
# cylinders (d = 1 cm, treated as discs of unit thickness, as PFC2D), stacked hexagonally in 6
# layers 6-5-6-5-6-5 against the left wall of a 26 cm tank, held by a plate that is lifted
# quickly at t = 0.  The paper's material: rho = 2700 kg/m^3, E = 69 GPa, nu = 0.3, mu = 0.45;
# dt = 1e-6 s to 0.5 s.  Not in the paper (our choices, scene parameters): the plate is lifted at
# 1 m/s (it clears the 5.3 cm stack in ~0.05 s), wall friction 0.45 like the cylinders, normal
# damping ratio 0.2 (restitution ~0.53) and shear 0.2.
name: dry_collapse_2d
dim: 2
domain: {min: [-0.01, -0.01], max: [0.27, 0.2]}
time: {end: 0.5}
dem:
  dt: auto
  dt_factor: 0.9              # the paper used 1e-6 s; our guaranteed-stable bound for these contacts is 3.8e-7 s
dem_particles:
  - name: cylinders
    arrangement: hex
    min: [0.0, 0.0]
    max: [0.06, 0.055]          # 6 discs of 1 cm per even row, 5 per odd row, 6 rows
    radius: 0.005
    density: 2700.0
    youngs_modulus: 69.0e9
    poisson: 0.3
    friction: 0.45
    damping_normal: 0.2
    damping_shear: 0.2
dem_walls:
  - {name: floor, type: segment, start: [0.0, 0.0], end: [0.26, 0.0], friction: 0.45}
  - {name: left, type: segment, start: [0.0, 0.0], end: [0.0, 0.15], friction: 0.45}
  - {name: right, type: segment, start: [0.26, 0.0], end: [0.26, 0.15], friction: 0.45}
  - name: plate
    type: segment
    start: [0.06, 0.0]
    end: [0.06, 0.08]
    friction: 0.45
    motion: {type: linear, velocity: [0.0, 1.0]}
output: {every: 0.01, checkpoint_every: 0.1, snapshots: [0.0, 0.1, 0.3, 0.5], series_every: 0.001}
report: {type: granular_collapse, monotonic_from: 0.06}   # the plate clears the stack at 0.053 s
