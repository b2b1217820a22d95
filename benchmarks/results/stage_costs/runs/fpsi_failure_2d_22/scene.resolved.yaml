name: fpsi_failure_2d
extends: null
dim: 2
quality: null
gravity: null
domain:
  min:
  - -0.006
  - -0.006
  max:
  - 0.256
  - 0.16
  periodic: null
time:
  end: 0.010999359452302297
  dt: auto
  cfl: 0.25
  viscous_factor: 0.125
  force_factor: 0.25
fluid:
  density: 1000.0
  viscosity: 0.00089
  sound_speed: 30.0
  max_velocity: 3.0
  sound_speed_factor: 10.0
  gamma: 7.0
  background_pressure: 0.0
sph:
  dx: 0.0015
  h_over_dx: 1.3
  kernel: wendland_c2
  viscosity: morris
  artificial_viscosity: 0.1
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
- name: column
  min:
  - 0.0
  - 0.0
  max:
  - 0.0495
  - 0.1005
  velocity: null
  initial_pressure: hydrostatic
walls:
- name: tank
  type: tank
  min:
  - 0.0
  - 0.0
  max:
  - 0.25
  - 0.15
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
  dt: 5.1350884464529864e-06
  dt_factor: 0.5
  local_damping: 0.0
  attractive_normal_force: true
  resort_every: 100
  overlap_limit: 0.9
  liggghts_input: null
  liggghts_ranks: 1
  walls_from_sph: false
coupling:
  drag: ergun_wen_yu
  buoyancy: pressure_gradient
  lubrication: reynolds
  lubrication_cutoff: 0.1
  lubrication_min_gap: 0.01
  smoothing_length: 0.003
  voidage_min: 0.2
  solid_volume_2d: sphere_layer
  structure_inside_radius: 0.5
dem_particles:
- name: beads
  arrangement: hex
  min:
  - 0.0
  - 0.0
  max:
  - 0.03
  - 0.02
  positions: null
  radius: 0.0012
  density: 2500.0
  kn: 10000000.0
  ks: 8571428.57142857
  youngs_modulus: 5000000.0
  poisson: 0.25
  friction: 0.3
  damping_normal: 0.3
  damping_shear: 0.3
  velocity: null
  spacing: 0.0024
dem_structures:
- name: wall
  type: block
  min:
  - 0.05
  - 0.0
  max:
  - 0.062
  - 0.11
  radius: 0.001
  density: 2000.0
  youngs_modulus: 10000000.0
  poisson: 0.2
  tensile_strength: 40000.0
  shear_strength: 80000.0
  friction: 0.5
  damping_normal: 0.2
  damping_shear: 0.2
  calibrate: none
  unbonded_contact: material
dem_walls:
- name: tank:x-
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
  friction: 0.5
  motion:
    type: fixed
    velocity: null
    start: 0.0
    stop: .inf
    amplitude: null
    frequency: null
  type: segment
- name: tank:x+
  start:
  - 0.25
  - 0.0
  end:
  - 0.25
  - 0.15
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
- name: tank:y-
  start:
  - 0.0
  - 0.0
  end:
  - 0.25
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
dem_constraints:
- name: base
  min:
  - 0.049
  - -0.001
  max:
  - 0.063
  - 0.0028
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
  every: 0.01
  checkpoint_every: 0.05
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
