# 3D version of the Martin & Moyce n^2 = 2 column (a = 2.25 in wide, 2a high, a/2 deep) in a tank 5a long
# (run to T* ~ 2.8); the same front comparison as dam_break_2d (a 3D slice of a 2D problem: side walls are
# no-slip, so the front is slightly slower than in 2D).
name: dam_break_3d
dim: 3
domain: {min: [-0.009, -0.009, -0.009], max: [0.2954, 0.0376, 0.14]}
time: {end: 0.15}
sph:
  dx: 0.0028575                # a / 20
  artificial_viscosity: 0.1
  density_diffusion: molteni
fluid_blocks:
  - {name: column, min: [0.0, 0.0, 0.0], max: [0.05715, 0.028575, 0.1143]}
walls:
  - {name: tank, type: tank, min: [0.0, 0.0, 0.0], max: [0.28575, 0.028575, 0.13], open: [z+]}
output: {every: 0.01, checkpoint_every: 0.05, front_every: 0.0005}
report: {type: dam_break_front, column_width: 0.05715}
