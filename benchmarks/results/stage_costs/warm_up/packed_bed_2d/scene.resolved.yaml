name: packed_bed_2d
extends: null
dim: 2
quality: null
gravity:
- 0.625
- 0.0
domain:
  min:
  - 0.0
  - 0.0
  max:
  - 0.06
  - 0.012
  periodic:
  - true
  - true
time:
  end: 0.01422879908935686
  dt: auto
  cfl: 0.25
  viscous_factor: 0.125
  force_factor: 0.25
fluid:
  density: 1000.0
  viscosity: 0.001
  sound_speed: 20.0
  max_velocity: 0.3872983346207417
  sound_speed_factor: 10.0
  gamma: 7.0
  background_pressure: 1000.0
sph:
  dx: 0.001
  h_over_dx: 1.3
  kernel: wendland_c2
  viscosity: morris
  artificial_viscosity: 0.0
  pressure_form: volume
  anticlump: monaghan
  anticlump_epsilon: 0.2
  anticlump_positive: 0.0
  anticlump_n: 4
  tension: clip
  tension_limit: 0.01
  density_diffusion: molteni
  delta: 0.3
  resort_every: 50
fluid_blocks:
- name: water
  min:
  - 0.0
  - 0.0
  max:
  - 0.06
  - 0.012
  velocity: null
  initial_pressure: zero
walls: []
dem:
  engine: reference
  dt: 0.00013949803028781235
  dt_factor: 0.5
  local_damping: 0.0
  attractive_normal_force: true
  resort_every: 100
  overlap_limit: 0.5
  liggghts_input: null
  liggghts_ranks: 1
  walls_from_sph: false
coupling:
  drag: ergun_wen_yu
  buoyancy: pressure_gradient
  lubrication: none
  lubrication_cutoff: 0.1
  lubrication_min_gap: 0.01
  smoothing_length: 0.0013000000000000002
  voidage_min: 0.2
  solid_volume_2d: disc
  structure_inside_radius: 0.5
dem_particles:
- name: bed
  arrangement: square
  min:
  - 0.02
  - 0.0
  max:
  - 0.04
  - 0.012
  positions: null
  radius: 0.0002
  density: 2500.0
  kn: 1000.0
  ks: 1000.0
  youngs_modulus: null
  poisson: 0.3
  friction: 0.5
  damping_normal: 0.0
  damping_shear: 0.0
  velocity: null
  spacing: 0.0005
dem_structures: []
dem_walls: []
dem_constraints:
- name: bed_support
  min:
  - 0.019
  - -0.001
  max:
  - 0.041
  - 0.013
  fix:
  - x
  - y
  - spin
  velocity: null
dem_loads: []
probes: []
dem_probes: []
stability:
  density_band:
  - 0.8
  - 1.2
  on_violation: exclude
  exclude_cap: 0.001
perturbation:
  jitter: 0.0
  dem_jitter: 0.0
  seed: 0
output:
  every: 0.002
  checkpoint_every: 0.05
  front_every: 0.0
  front_axis: 0
  progress: false
  snapshots: []
  probe_every: 0.0
  series_every: 0.001
report:
  type: none
  column_width: null
  structure: 0
  grip: 1
  load: 0
  probe: 0
  bed: 0
  reference_run: null
  monotonic_from: 0.0
