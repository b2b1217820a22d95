# Plane Poiseuille flow (Morris et al. 1997): a periodic channel of width L = 1 mm between no-slip
# walls, driven by a body force F = 1e-4 m/s^2; steady u(y) = F y (L - y) / (2 nu), u_max = 1.25e-5 m/s.
name: poiseuille_2d
dim: 2
gravity: [1.0e-4, 0.0]          # the driving body force [m/s^2]
domain: {min: [0.0, -0.00012], max: [0.00048, 0.00112], periodic: [true, false]}
time: {end: 1.0}
fluid: {density: 1000.0, viscosity: 1.0e-3, sound_speed: 1.25e-3}
sph:
  dx: 4.0e-5                    # L / 25
  # Morris' viscous operator on a regular lattice at h = 1.3 dx: cubic spline 0.4% error in the
  # steady profile, Wendland C2 4.2% (measured; docs/validation.md), so this case uses the spline.
  kernel: cubic_spline
fluid_blocks:
  - {name: channel, min: [0.0, 0.0], max: [0.00048, 0.001], initial_pressure: zero}
walls:
  - {name: bottom, type: slab, min: [0.0, -0.00012], max: [0.00048, 0.0]}
  - {name: top, type: slab, min: [0.0, 0.001], max: [0.00048, 0.00112]}
output: {every: 0.1, checkpoint_every: 0.5}
