name: dam_break_2d
extends: null
dim: 2
quality: null
gravity: null
domain:
  min:
  - -0.038575
  - -0.038575
  max:
  - 0.49577499999999997
  - 0.2
  periodic: null
time:
  end: 0.3645703708312593
  dt: auto
  cfl: 0.25
  viscous_factor: 0.125
  force_factor: 0.25
fluid:
  density: 1000.0
  viscosity: 0.001
  sound_speed: 21.178130229083017
  max_velocity: 2.117813022908302
  sound_speed_factor: 10.0
  gamma: 7.0
  background_pressure: 0.0
sph:
  dx: 0.005715
  h_over_dx: 1.3
  kernel: wendland_c2
  viscosity: morris
  artificial_viscosity: 0.1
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
  - 0.05715
  - 0.1143
  velocity: null
  initial_pressure: hydrostatic
walls:
- name: tank
  type: tank
  min:
  - 0.0
  - 0.0
  max:
  - 0.4572
  - 0.19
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
  dt: auto
  dt_factor: 0.5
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
  smoothing_length: 0.0074294999999999995
  voidage_min: 0.2
  solid_volume_2d: disc
  structure_inside_radius: 0.5
dem_particles: []
dem_structures: []
dem_walls: []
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
  checkpoint_every: 0.05
  front_every: 0.0005
  front_axis: 0
  progress: false
  snapshots: []
  probe_every: 0.0
  series_every: 0.0
report:
  type: none
  column_width: 0.05715
  structure: 0
  grip: 1
  load: 0
  probe: 0
  bed: 0
  reference_run: null
  monotonic_from: 0.0
