# 3D counterpart of cantilever_2d: a face-centred cubic bonded beam (cube axes along x, y, z;
# spheres R = 1 mm, node lines h = sqrt(2) R apart) with 6 x 6 node lines across (equivalent
# section B = H = 5.5 h = 7.78 mm) and L/H = 10, clamped over its first 3 layers (all degrees of
# freedom held), loaded in -y by F = 1.8 mN shared by the spheres of its last layer, brought to rest
# by local damping.  Report: tip deflection over F L^3 / (3 E B H^3/12) (tests/test_dem_bonds_3d.py
# measures 0.990 for this beam by dynamic relaxation; this case: 0.9896, static at 0.8 s).
name: cantilever_3d
dim: 3
gravity: [0.0, 0.0, 0.0]
domain: {min: [-0.01, -0.02, -0.01], max: [0.1, 0.03, 0.02]}
time: {end: 0.8}
dem: {dt: auto, dt_factor: 0.9, local_damping: 0.6}
dem_structures:
  - name: beam
    min: [0.0, 0.0, 0.0]
    max: [0.08262, 0.009072, 0.009072]   # 2R + 57 h along x (58 layers), 2R + 5 h across (6 lines)
    radius: 0.001
    density: 1000.0
    youngs_modulus: 1.0e7
    poisson: 0.2
    tensile_strength: 1.0e12
    shear_strength: 1.0e12
dem_constraints:
  - {name: clamp, min: [-0.001, -0.001, -0.001], max: [0.0045, 0.011, 0.011]}
dem_loads:
  - {name: tip, min: [0.081, -0.001, -0.001], max: [0.0835, 0.011, 0.011], force: [0.0, -1.8e-3, 0.0], ramp: 0.02}
output: {every: 0.01, checkpoint_every: 0.1, series_every: 0.001, snapshots: [0.0, 0.8]}
report: {type: cantilever, structure: 0, load: 0}
