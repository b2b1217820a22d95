name: gate_failure_2d
extends: null
dim: 2
quality: null
gravity: null
domain:
  min:
  - -0.006
  - -0.006
  max:
  - 0.306
  - 0.6
  periodic: null
time:
  end: 0.01784839820442734
  dt: auto
  cfl: 0.25
  viscous_factor: 0.125
  force_factor: 0.25
fluid:
  density: 1000.0
  viscosity: 0.001
  sound_speed: 19.858549795994673
  max_velocity: 1.9858549795994673
  sound_speed_factor: 10.0
  gamma: 7.0
  background_pressure: 0.0
sph:
  dx: 0.0015
  h_over_dx: 1.3
  kernel: wendland_c2
  viscosity: morris
  artificial_viscosity: 0.05
  pressure_form: density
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
  - 0.3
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
  dt: 3.7599322107493874e-06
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
  smoothing_length: 0.0019500000000000001
  voidage_min: 0.2
  solid_volume_2d: disc
  structure_inside_radius: 0.5
dem_particles: []
dem_structures:
- name: gate
  type: block
  min:
  - 0.15
  - 0.0
  max:
  - 0.154
  - 0.04
  radius: 0.0005
  density: 1100.0
  youngs_modulus: 5000000.0
  poisson: 0.3
  tensile_strength: 50000.0
  shear_strength: 100000.0
  friction: 0.5
  damping_normal: 0.1
  damping_shear: 0.1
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
  - 0.3
  - 0.0
  end:
  - 0.3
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
  - 0.3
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
  - 0.149
  - -0.001
  max:
  - 0.155
  - 0.0008
  fix:
  - x
  - y
  - spin
  velocity: null
dem_loads: []
probes: []
dem_probes:
- name: top
  min:
  - 0.149
  - 0.038
  max:
  - 0.155
  - 0.041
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
