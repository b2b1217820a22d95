# Low-velocity impact (PAPER.md §7): a free disc (R = 2 mm, 2000 kg/m^3) strikes a weakly bonded
# hexagonal block (20 mm x 20 mm, R = 1 mm, E = 10 MPa, nu = 0.2, bond strengths 1 kPa) at 1 m/s,
# with no gravity, walls or supports: momentum is conserved, the disc rebounds without passing
# through, and the bonds near the impact break in tension and shear (breaks.csv, summary).
# The speed was 0.5 m/s while broken pairs met with the paper's 1% contact share; with the
# default unbonded_contact: material a broken pair no longer collapses into its neighbours and
# 0.5 m/s breaks one bond (tests/test_dem_bonds.py measures both variants), so the case strikes
# at 1 m/s, where the default breaks bonds in both modes: 97-129 tension and 48-57 shear breaks
# over an 8-member ensemble (benchmarks/ensembles.py; member 0: 109 and 55).
name: impact_2d
dim: 2
gravity: [0.0, 0.0]
domain: {min: [-0.03, -0.03], max: [0.06, 0.05]}
time: {end: 0.01}
dem: {dt: auto, dt_factor: 0.3}
dem_structures:
  - name: block
    min: [0.0, 0.0]
    max: [0.02, 0.02]
    radius: 0.001
    density: 1000.0
    youngs_modulus: 1.0e7
    poisson: 0.2
    tensile_strength: 1.0e3
    shear_strength: 1.0e3
dem_particles:
  - name: striker
    arrangement: list
    positions: [[-0.0035, 0.01]]
    radius: 0.002
    density: 2000.0
    kn: 142908.0         # the block particles' own contact stiffness (their 1% share of K, docs/theory.md)
    ks: 142908.0
    friction: 0.5
    velocity: [1.0, 0.0]
output: {every: 0.0005, checkpoint_every: 0.005, series_every: 0.0001, snapshots: [0.0, 0.005, 0.01]}
