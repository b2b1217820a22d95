name: sedimentation_2d
extends: null
dim: 2
quality: null
gravity: null
domain:
  min:
  - -0.006
  - -0.006
  max:
  - 0.026
  - 0.07
  periodic: null
time:
  end: 0.10439470384788438
  dt: auto
  cfl: 0.25
  viscous_factor: 0.125
  force_factor: 0.25
fluid:
  density: 1000.0
  viscosity: 0.01
  sound_speed: 15.344054223053307
  max_velocity: 1.5344054223053307
  sound_speed_factor: 10.0
  gamma: 7.0
  background_pressure: 0.0
sph:
  dx: 0.0015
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
  delta: 0.1
  resort_every: 50
fluid_blocks:
- name: water
  min:
  - 0.0
  - 0.0
  max:
  - 0.0195
  - 0.06
  velocity: null
  initial_pressure: hydrostatic
walls:
- name: box
  type: tank
  min:
  - 0.0
  - 0.0
  max:
  - 0.0195
  - 0.064
  open:
  - y+
  layers: 3
  motion:
    type: fixed
    velocity: null
    start: 0.0
    stop: .inf
    amplitude: null
    frequency: null
dem:
  engine: reference
  dt: 4.7009818457191145e-06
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
  buoyancy: archimedes
  lubrication: reynolds
  lubrication_cutoff: 0.1
  lubrication_min_gap: 0.01
  smoothing_length: 0.005
  voidage_min: 0.2
  solid_volume_2d: disc
  structure_inside_radius: 0.5
dem_particles:
- name: particle
  arrangement: list
  min: null
  max: null
  positions:
  - - 0.00975
    - 0.04
  radius: 0.00125
  density: 1250.0
  kn: 20000000.0
  ks: 16470588.235294119
  youngs_modulus: 10000000.0
  poisson: 0.3
  friction: 0.3
  damping_normal: 0.3
  damping_shear: 0.0
  velocity: null
  spacing: 0.0025
dem_structures: []
dem_walls:
- name: box:x-
  start:
  - 0.0
  - 0.0
  end:
  - 0.0
  - 0.064
  point: null
  normal: null
  centre: null
  axis1: null
  axis2: null
  half_lengths: null
  friction: 0.5
  motion:
    type: fixed
    velocity: null
    start: 0.0
    stop: .inf
    amplitude: null
    frequency: null
  type: segment
- name: box:x+
  start:
  - 0.0195
  - 0.0
  end:
  - 0.0195
  - 0.064
  point: null
  normal: null
  centre: null
  axis1: null
  axis2: null
  half_lengths: null
  friction: 0.5
  motion:
    type: fixed
    velocity: null
    start: 0.0
    stop: .inf
    amplitude: null
    frequency: null
  type: segment
- name: box:y-
  start:
  - 0.0
  - 0.0
  end:
  - 0.0195
  - 0.0
  point: null
  normal: null
  centre: null
  axis1: null
  axis2: null
  half_lengths: null
  friction: 0.5
  motion:
    type: fixed
    velocity: null
    start: 0.0
    stop: .inf
    amplitude: null
    frequency: null
  type: segment
dem_constraints: []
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
  every: 0.05
  checkpoint_every: 0.25
  front_every: 0.0
  front_axis: 0
  progress: false
  snapshots: []
  probe_every: 0.0
  series_every: 0.002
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
