# Water at rest in a tank: after settling, pressure = rho g (H - y) and the particles stay ordered.
name: static_tank_2d
dim: 2
domain: {min: [-0.016, -0.016], max: [0.216, 0.3]}
time: {end: 1.0}
sph:
  dx: 0.005
  density_diffusion: molteni
fluid_blocks:
  - {name: water, min: [0.0, 0.0], max: [0.2, 0.2]}
walls:
  - {name: tank, type: tank, min: [0.0, 0.0], max: [0.2, 0.28], open: [y+]}
output: {every: 0.1, checkpoint_every: 0.5}
