name: cantilever_2d
extends: null
dim: 2
quality: null
gravity:
- 0.0
- 0.0
domain:
  min:
  - -0.01
  - -0.02
  max:
  - 0.22
  - 0.03
  periodic: null
time:
  end: 0.09168592967674524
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
  dt: 7.627781171110253e-06
  dt_factor: 0.9
  local_damping: 0.3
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
dem_particles: []
dem_structures:
- name: beam
  type: block
  min:
  - 0.0
  - 0.0
  max:
  - 0.20907
  - 0.01067
  radius: 0.001
  density: 1000.0
  youngs_modulus: 10000000.0
  poisson: 0.2
  tensile_strength: 1000000000000.0
  shear_strength: 1000000000000.0
  friction: 0.5
  damping_normal: 0.0
  damping_shear: 0.0
  calibrate: none
  unbonded_contact: material
dem_walls: []
dem_constraints:
- name: clamp
  min:
  - 0.0
  - -0.001
  max:
  - 0.0065
  - 0.012
  fix:
  - x
  - y
  - spin
  velocity: null
dem_loads:
- name: tip
  min:
  - 0.20608
  - -0.001
  max:
  - 0.20907
  - 0.012
  force:
  - 0.0
  - -0.06
  start: 0.0
  ramp: 0.1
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
  checkpoint_every: 0.5
  front_every: 0.0
  front_axis: 0
  progress: false
  snapshots: []
  probe_every: 0.0
  series_every: 0.005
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
