name: dry_collapse_2d
extends: null
dim: 2
quality: null
gravity: null
domain:
  min:
  - -0.01
  - -0.01
  max:
  - 0.27
  - 0.2
  periodic: null
time:
  end: 0.03929025085033533
  dt: auto
  cfl: 0.25
  viscous_factor: 0.125
  force_factor: 0.25
fluid:
  density: 1000.0
  viscosity: 0.001
  sound_speed: auto
  max_velocity: auto
  sound_speed_factor: 10.0
  gamma: 7.0
  background_pressure: 0.0
sph:
  dx: null
  h_over_dx: 1.3
  kernel: wendland_c2
  viscosity: morris
  artificial_viscosity: 0.0
  pressure_form: auto
  anticlump: monaghan
  anticlump_epsilon: 0.2
  anticlump_positive: 0.0
  anticlump_n: 4
  tension: clip
  tension_limit: 0.01
  density_diffusion: none
  delta: 0.1
  resort_every: 50
fluid_blocks: []
walls: []
dem:
  engine: reference
  dt: 3.457522712702318e-07
  dt_factor: 0.9
  local_damping: 0.0
  attractive_normal_force: true
  resort_every: 100
  overlap_limit: 0.5
  liggghts_input: null
  liggghts_ranks: 1
  walls_from_sph: true
coupling:
  drag: ergun_wen_yu
  buoyancy: pressure_gradient
  lubrication: reynolds
  lubrication_cutoff: 0.1
  lubrication_min_gap: 0.01
  smoothing_length: auto
  voidage_min: 0.2
  solid_volume_2d: disc
  structure_inside_radius: 0.5
dem_particles:
- name: cylinders
  arrangement: hex
  min:
  - 0.0
  - 0.0
  max:
  - 0.06
  - 0.055
  positions: null
  radius: 0.005
  density: 2700.0
  kn: 138000000000.0
  ks: 113647058823.52942
  youngs_modulus: 69000000000.0
  poisson: 0.3
  friction: 0.45
  damping_normal: 0.2
  damping_shear: 0.2
  velocity: null
  spacing: 0.01
dem_structures: []
dem_walls:
- name: floor
  type: segment
  start:
  - 0.0
  - 0.0
  end:
  - 0.26
  - 0.0
  point: null
  normal: null
  centre: null
  axis1: null
  axis2: null
  half_lengths: null
  friction: 0.45
  motion:
    type: fixed
    velocity: null
    start: 0.0
    stop: .inf
    amplitude: null
    frequency: null
- name: left
  type: segment
  start:
  - 0.0
  - 0.0
  end:
  - 0.0
  - 0.15
  point: null
  normal: null
  centre: null
  axis1: null
  axis2: null
  half_lengths: null
  friction: 0.45
  motion:
    type: fixed
    velocity: null
    start: 0.0
    stop: .inf
    amplitude: null
    frequency: null
- name: right
  type: segment
  start:
  - 0.26
  - 0.0
  end:
  - 0.26
  - 0.15
  point: null
  normal: null
  centre: null
  axis1: null
  axis2: null
  half_lengths: null
  friction: 0.45
  motion:
    type: fixed
    velocity: null
    start: 0.0
    stop: .inf
    amplitude: null
    frequency: null
- name: plate
  type: segment
  start:
  - 0.06
  - 0.0
  end:
  - 0.06
  - 0.08
  point: null
  normal: null
  centre: null
  axis1: null
  axis2: null
  half_lengths: null
  friction: 0.45
  motion:
    type: linear
    velocity:
    - 0.0
    - 1.0
    start: 0.0
    stop: .inf
    amplitude: null
    frequency: null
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
  every: 0.01
  checkpoint_every: 0.1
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
  monotonic_from: 0.06
