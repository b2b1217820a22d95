# Normal impact of two discs (PAPER.md §3, eqs. 9 and 15): equal discs, R = 10 mm, 2500 kg/m^3,
# K^n = 1e6 N/m each (the pair's 5e5 N/m in series), beta_n = 0.3, head-on at 0.5 m/s each, no
# gravity, friction or walls.  The linear spring-dashpot is a damped oscillator of the overlap, so
# its restitution and contact time are closed forms:
#   e = exp(-pi beta / sqrt(1 - beta^2)) = 0.3723,  t_c = pi / (omega_0 sqrt(1 - beta^2)) = 2.919 ms,
#   omega_0 = sqrt(k / m_eff) = 1128 rad/s with k = 5e5 N/m and m_eff = m / 2 = 0.393 kg;
# with dem.attractive_normal_force false (the force clipped at zero, as YADE and LIGGGHTS'
# limitForce, and YADE's law always) the law is Schwager & Poeschel's (2007): e = 0.4510; its force
# vanishes at 2.654 / omega_0 = 2.352 ms with the overlap still open, which then closes force-free:
# the overlap lasts 2.884 ms.
# The report (report.type restitution) takes e and t_c from the discs' free flight before and
# after the contact (the first and last frames: the contact starts at gap / closing speed and ends
# at t_last - gap_last / opening speed), so no frame has to fall inside the 3 ms contact.
# dem.dt is set for 40 steps per contact (t_c / 40 = 7.296e-5 s).
# `sphdem bench accuracy restitution_2d` sweeps the steps per contact (coupler/studies/accuracy.py).
name: restitution_2d
dim: 2
gravity: [0.0, 0.0]
domain: {min: [-0.05, -0.03], max: [0.05, 0.03]}
time: {end: 0.02}
dem: {dt: 7.296e-5}
dem_particles:
  - name: discs
    arrangement: list
    positions: [[-0.015, 0.0]]
    velocity: [0.5, 0.0]
    radius: 0.01
    density: 2500.0
    kn: 1.0e6
    ks: 1.0e6
    friction: 0.0
    damping_normal: 0.3
  - name: partner
    arrangement: list
    positions: [[0.015, 0.0]]
    velocity: [-0.5, 0.0]
    radius: 0.01
    density: 2500.0
    kn: 1.0e6
    ks: 1.0e6
    friction: 0.0
    damping_normal: 0.3
output: {every: 0.005, checkpoint_every: 0.02, series_every: 0.001, snapshots: []}
report: {type: restitution}
