# Martin & Moyce (1952) dam break, n^2 = 2: a water column a wide and 2a high (a = 2.25 in) released
# at t = 0 in a tank; the surge front Z* = z/a vs T* = t sqrt(2g/a) is compared with the data.
name: dam_break_2d
dim: 2
domain: {min: [-0.01, -0.01], max: [0.4672, 0.2]}
time: {end: 0.25}
fluid: {density: 1000.0, viscosity: 1.0e-3}
sph:
  dx: 0.00142875          # a / 40
  h_over_dx: 1.3
  kernel: wendland_c2
  artificial_viscosity: 0.1
  density_diffusion: molteni
fluid_blocks:
  - {name: column, min: [0.0, 0.0], max: [0.05715, 0.1143]}
walls:
  - {name: tank, type: tank, min: [0.0, 0.0], max: [0.45720, 0.19], open: [y+]}
output: {every: 0.01, checkpoint_every: 0.05, front_every: 0.0005}
report: {type: dam_break_front, column_width: 0.05715}
