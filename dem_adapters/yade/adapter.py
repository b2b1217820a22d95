"""YADE 2023.02a (Debian `yade python3-yade`) behind the adapter contract (dem_adapters/base.py),
in the sphdem process through YADE's Python module.

Each adapter builds its own YADE scene (`O.addScene()`) and switches to it before every call, so
that several adapters (a test comparing engines, a restart check) do not share bodies.  Bodies
0..N-1 are the particles in the section's order (their id is the body id); walls follow.  The
engines are YADE's own: `ForceResetter`, the collider, `InteractionLoop` with the linear
viscoelastic contact (dem_adapters/yade/model.py says how the parameters map) and
`NewtonIntegrator` (leapfrog; its numerical damping is `dem.local_damping`; held particles are
blocked DOFs).  `advance` runs the sub-steps as YADE steps (`O.step()`; `O.run(n, True)` costs
~40 ms a call whatever n), placing moving walls only where their velocity changes; per-body
Python work (the fluid forces in, the state out) happens once per coupling step, not per sub-step.
"""
import contextlib
import importlib.util
import io
import math
import os
import sys
import warnings

import numpy as np

from dem_adapters.base import FREE, SHEAR, STRUCTURE, TENSION, BondBreak, Capabilities, DEMAdapter, DEMState, EngineError
from dem_adapters.blocks import constraint_holds
from dem_adapters.lattice import in_box
from dem_adapters.reference.packing import fcc_lattice_3d, hex_lattice_2d, touching_pairs
from dem_adapters.yade import model
from sph.boundaries import Fixed, Linear, make_motion

YADE_PY = "/usr/lib/x86_64-linux-gnu/yade-double/py"     # python3-yade's module folder (Debian 12)
_YADE = None


def _on_path():
    if os.path.isdir(YADE_PY) and YADE_PY not in sys.path:
        sys.path.append(YADE_PY)


def available():
    """None if YADE's Python module can be imported here, else why not (cheap: no import)."""
    _on_path()
    try:
        spec = importlib.util.find_spec("yade")
    except (ImportError, ValueError):
        spec = None
    if spec is None:
        return f"YADE's Python module is not installed (looked in {YADE_PY} and sys.path)"
    return None


def yade():
    """The imported `yade` module (first call: imports it, keeping its start-up banner off stdout)."""
    global _YADE
    if _YADE is None:
        _on_path()
        with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)    # YADE's own docstrings
            import yade as y
            import yade.wrapper  # noqa: F401  (the engine and functor classes)
            import yade.utils  # noqa: F401
        _YADE = y
    return _YADE


def rows(vectors, n):
    """(n, 3) array of YADE Vector3s.  Indexed explicitly: tuple(v) iterates a Vector3 through
    Python's fallback protocol, 5 us a vector against 1 us (measured, 1000 bodies)."""
    return np.array([(v[0], v[1], v[2]) for v in vectors], dtype=float).reshape(n, 3)


class YadeAdapter(DEMAdapter):
    name = "yade"
    # supports_2d_discs: a 2D scene runs as spheres held in the plane with the discs' mass and
    # moment of inertia; the drag is held over a coupling step (no implicit drag); bonds through
    # YADE's cohesive contact (free particles and walls meet a structure through YADE's frictional
    # contact, model.structure_contact)
    capabilities = Capabilities(clips_normal_force=True, supports_2d_discs=True, supports_3d_spheres=True, supports_moving_walls=True,
                                supports_checkpoint=True, supports_bonds=True)

    def __init__(self):
        self.sid = None
        self.coupling = None
        self.n = 0

    # ------------------------------------------------------------------ the YADE scene
    def _use(self):
        O = yade().O
        if O.thisScene != self.sid:
            O.switchToScene(self.sid)
        return O

    def initialize(self, section, comm=None):
        model.refuse_unsupported(section)
        y = yade()
        w, O, utils = y.wrapper, y.O, y.utils
        self.section = section
        self.dim = dim = int(section["dim"])
        self.sid = O.addScene()
        O = self._use()
        blocks = section.get("particles", [])
        lo = np.asarray(section["domain"]["min"], float)
        hi = np.asarray(section["domain"]["max"], float)
        span = float(np.linalg.norm(hi - lo))
        radius, mass, inertia, kind = [], [], [], []
        bonded = section.get("bonded_blocks", [])
        lattice = hex_lattice_2d if dim == 2 else fcc_lattice_3d
        bonded_x = [lattice(b["min"], b["max"], b["radius"])[:, :dim] for b in bonded]
        x_all = np.concatenate([np.asarray(b["x"], float) for b in blocks] + bonded_x) if blocks or bonded \
            else np.zeros((0, dim))
        held, held_v = constraint_holds(section.get("constraints", []), x_all)
        start = 0
        for blk in blocks:
            n = np.asarray(blk["x"]).shape[0]
            if blk.get("fixed") is not None:
                held[start:start + n] |= np.broadcast_to(np.asarray(blk["fixed"], dtype=np.int8), (n,))
            start += n
        row = 0
        for k, blk in enumerate(blocks):
            mat = O.materials.append(w.ViscElMat(**model.block_material(dim, blk, section.get("bonded_blocks", []),
                                                                       f"dem_particles[{k}]")))
            x = np.asarray(blk["x"], float)
            v = np.zeros((x.shape[0], 3))
            if blk.get("v") is not None:
                v[:, :dim] = np.broadcast_to(np.asarray(blk["v"], float), (x.shape[0], dim))
            row = self._add_spheres(O, utils, blk, mat, x, v, held, held_v, row, FREE, (radius, mass, inertia, kind))
        pairs, strength = [], []
        for blk, x in zip(bonded, bonded_x):
            mat = O.materials.append(w.CohFrictMat(**model.bond_material(dim, blk)))
            first = row
            row = self._add_spheres(O, utils, blk, mat, x, np.zeros((x.shape[0], 3)), held, held_v, row, STRUCTURE,
                                    (radius, mass, inertia, kind))
            pairs.append(touching_pairs(x, blk["radius"]) + first)
            area = model.bond_section(dim, blk["radius"])[0]
            strength.append(np.tile([area, blk["tensile_strength"], blk["shear_strength"]], (pairs[-1].shape[0], 1)))
        self.bonded = bonded
        self.bond_pairs = np.concatenate(pairs).astype(np.int64) if pairs else np.zeros((0, 2), np.int64)
        # per bond: area [m²], σ_c, τ_c [Pa]; intact; the stresses at the last scan [Pa]
        self.bond_strength = np.concatenate(strength) if strength else np.zeros((0, 3))
        self.intact = np.ones(self.bond_pairs.shape[0], dtype=bool)
        self.bond_sigma = np.zeros(self.bond_pairs.shape[0])
        self.bond_tau = np.zeros(self.bond_pairs.shape[0])
        self.bond_ratio = np.zeros(self.bond_pairs.shape[0])    # max(σ/σ_c, τ/τ_c) at the last full scan
        self.hot = np.zeros(0, dtype=np.int64)                  # bonds scanned after every step
        self.breaks = []
        self.n = sum(r.size for r in radius)
        # prescribed loads: (particle ids, total force (3), start, ramp) each
        self.loads = []
        for ld in section.get("loads", []):
            ids = np.flatnonzero(in_box(x_all, ld["min"], ld["max"]))
            f = np.zeros(3)
            f[:dim] = ld["force"]
            self.loads.append((ids, f, float(ld.get("start", 0.0)), float(ld.get("ramp", 0.0))))
        self.load_force = np.zeros((self.n, 3))      # the loads now [N] (part of YADE's permanent forces)
        self.fluid_force = np.zeros((self.n, 3))     # what YADE holds as permanent forces [N]
        self.ids = np.arange(self.n, dtype=np.int32)
        self.radius = np.concatenate(radius) if radius else np.zeros(0)
        self.mass = np.concatenate(mass) if mass else np.zeros(0)
        self.inertia = np.concatenate(inertia) if inertia else np.zeros(0)
        self.kind = np.concatenate(kind) if kind else np.zeros(0, np.int8)
        # 1 where a velocity component / the spin is free, 0 where held (the half kicks skip those)
        self.free_v = np.ones((self.n, 3))
        for d in range(dim):
            self.free_v[(held & (1 << d)) != 0, d] = 0.0
        self.free_w = np.where((held & 8) != 0, 0.0, 1.0)[:, None] * np.ones((1, 3))
        self.walls = []                              # (body id, centre (3), motion) of every wall
        for wall in section.get("walls", []):
            mat = O.materials.append(w.ViscElMat(**model.wall_material(wall, blocks)))
            shape = model.wall_body(dim, wall, span)
            if shape[0] == "wall":
                body = utils.wall(tuple(shape[1]), shape[2], material=mat)
            else:
                _, c, half, rot = shape
                q = y.minieigenHP.Quaternion(y.minieigenHP.Matrix3(*rot.ravel()))
                body = utils.box(tuple(c), tuple(half), orientation=q, fixed=True, material=mat)
            bid = O.bodies.append(body)
            self.walls.append((bid, np.array(O.bodies[bid].state.pos), make_motion(dim, wall.get("motion"))))
        g = np.zeros(3)
        if section.get("gravity") is not None:
            g[:dim] = section["gravity"]
        self.gravity = g
        # the integrator first: each step kicks and drifts with the forces at its start, then
        # evaluates the forces at the new positions, so that state() gives the force of the
        # positions it reports (as the reference engine does) and a step needs nothing else
        if bonded:
            # cohesive: the touching pairs are found with 1% margin and bonded at the first
            # evaluation below (setCohesionNow), then contacts are found as usual and not bonded.
            # A free particle or a wall meets a structure particle through YADE's fallback for
            # two different FrictMat kinds (model.structure_contact): FrictPhys, Cundall-Strack
            bo1 = w.Bo1_Sphere_Aabb(aabbEnlargeFactor=1.01)
            ig2 = w.Ig2_Sphere_Sphere_ScGeom6D(interactionDetectionFactor=1.01)
            ip2 = w.Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(setCohesionNow=True, setCohesionOnNewContacts=False)
            forces = [w.ForceResetter(), w.InsertionSortCollider([bo1, w.Bo1_Wall_Aabb(), w.Bo1_Box_Aabb()]),
                      w.InteractionLoop([ig2, w.Ig2_Wall_Sphere_ScGeom(), w.Ig2_Box_Sphere_ScGeom()],
                                        [ip2, w.Ip2_ViscElMat_ViscElMat_ViscElPhys(), w.Ip2_FrictMat_FrictMat_FrictPhys()],
                                        [w.Law2_ScGeom6D_CohFrictPhys_CohesionMoment(
                                            useIncrementalForm=True, always_use_moment_law=False),
                                         w.Law2_ScGeom_ViscElPhys_Basic(), w.Law2_ScGeom_FrictPhys_CundallStrack()])]
        else:
            forces = [w.ForceResetter(),
                      w.InsertionSortCollider([w.Bo1_Sphere_Aabb(), w.Bo1_Wall_Aabb(), w.Bo1_Box_Aabb()]),
                      w.InteractionLoop([w.Ig2_Sphere_Sphere_ScGeom(), w.Ig2_Wall_Sphere_ScGeom(),
                                         w.Ig2_Box_Sphere_ScGeom()],
                                        [w.Ip2_ViscElMat_ViscElMat_ViscElPhys()], [w.Law2_ScGeom_ViscElPhys_Basic()])]
        self.damping = float(section.get("local_damping", 0.0))
        O.engines = [w.NewtonIntegrator(damping=self.damping, dampGravity=True, gravity=tuple(g),
                                        warnNoForceReset=False)] + forces
        for e in O.engines:         # one thread: YADE's threads sum forces in an order that changes
            e.ompThreads = 1        # from run to run (dry_collapse_2d's runout: 0.149-0.167 m)
        O.dt = 0.5 * self.critical_dt()
        for e in forces:                             # the forces at t = 0, for the first kick
            e()
        if bonded:
            bo1.aabbEnlargeFactor, ig2.interactionDetectionFactor, ip2.setCohesionNow = -1.0, 1.0, False
            self._check_bonds(O)
        self.t = 0.0

    def _add_spheres(self, O, utils, blk, mat, x, v, held, held_v, row, kind_code, columns):
        """Append a block's spheres (centres x, velocities v (n, 3)) of material `mat` as bodies
        row, row + 1, ...: the block's mass and moment of inertia (the disc's in 2D), a
        constraint's prescribed velocity where one holds them, their blocked DOFs; extend the
        (radius, mass, inertia, kind) columns; returns the next row."""
        dim = self.dim
        n = x.shape[0]
        m = model.particle_mass(dim, blk["radius"], blk["density"])
        inert = (model.DISC_INERTIA if dim == 2 else model.SPHERE_INERTIA) * m * blk["radius"] ** 2
        for i in range(n):
            p = np.zeros(3)
            p[:dim] = x[i]
            b = utils.sphere(tuple(p), float(blk["radius"]), material=mat)
            b.state.mass = m
            b.state.inertia = (inert, inert, inert)
            given = ~np.isnan(held_v[row])
            v[i, :dim][given] = held_v[row][given]      # a constraint's prescribed velocity
            b.state.vel = tuple(v[i])
            b.state.blockedDOFs = model.blocked_dofs(dim, int(held[row]))
            O.bodies.append(b)
            row += 1
        for col, value, dtype in zip(columns, (float(blk["radius"]), m, inert, kind_code),
                                     (float, float, float, np.int8)):
            col.append(np.full(n, value, dtype=dtype))
        return row

    def _check_bonds(self, O):
        """Every touching pair of the lattice is a bond in YADE, with the shear limit of its
        cohesion alone while bonded (the reference's criterion, β̄ = 0)."""
        for k, (a, b) in enumerate(self.bond_pairs.tolist()):
            i = O.interactions[a, b] if O.interactions.has(a, b) else None
            if i is None or not i.isReal or i.phys.cohesionBroken:
                raise EngineError(f"yade engine: particles {a} and {b} of a bonded structure were not bonded",
                                  {"reason": "DEM engine failed", "engine": "yade", "time": 0.0, "particles": [a, b]})
            i.phys.cohesionDisablesFriction = True

    def _scan_bonds(self, O, t, only=None):
        """Find the bonds YADE broke since the last scan (their interaction gone, no longer real,
        or its cohesion broken) and log them at time t: mode by the larger of σ/σ_c and τ/τ_c at
        the last scan (their stresses); refresh the intact bonds' stresses.  `only`: scan these
        bonds (the hot ones, after every step); without it every intact bond, and the hot set is
        renewed: the bonds at 0.95 of a strength or set to reach it before the next full scan at
        twice their rise since the last (model.BOND_SCAN_STEPS)."""
        inter = O.interactions
        todo = np.flatnonzero(self.intact) if only is None else only[self.intact[only]]
        for k in todo.tolist():
            a, b = int(self.bond_pairs[k, 0]), int(self.bond_pairs[k, 1])
            i = inter[a, b] if inter.has(a, b) else None
            area, sc, tc = self.bond_strength[k]
            if i is None or not i.isReal or i.phys.cohesionBroken:
                self.intact[k] = False
                mode = TENSION if self.bond_sigma[k] / sc >= self.bond_tau[k] / tc else SHEAR
                self.breaks.append(BondBreak(t, a, b, mode, float(self.bond_sigma[k]), float(self.bond_tau[k])))
                continue
            ph, n = i.phys, i.geom.normal
            fn = ph.normalForce
            self.bond_sigma[k] = -(fn[0] * n[0] + fn[1] * n[1] + fn[2] * n[2]) / area
            fs = ph.shearForce
            self.bond_tau[k] = math.sqrt(fs[0] * fs[0] + fs[1] * fs[1] + fs[2] * fs[2]) / area
        if only is None:
            ratio = np.maximum(self.bond_sigma / self.bond_strength[:, 1], self.bond_tau / self.bond_strength[:, 2])
            rise = np.maximum(ratio - self.bond_ratio, 0.0)
            self.hot = np.flatnonzero(self.intact & ((ratio >= 0.95) | (ratio + 2.0 * rise >= 1.0)))
            self.bond_ratio = ratio

    def critical_dt(self):
        return model.critical_dt(self.dim, self.section.get("particles", []), self.section.get("bonded_blocks", []))

    # ------------------------------------------------------------------ state
    def state(self):
        O = self._use()
        d = self.dim
        bodies = O.bodies
        states = [bodies[i].state for i in range(self.n)]
        pos = rows((st.pos for st in states), self.n)
        vel = rows((st.vel for st in states), self.n)
        ang = rows((st.angVel for st in states), self.n)
        f = O.forces
        force = rows((f.f(i) for i in range(self.n)), self.n) - self.fluid_force - self.load_force
        bonds, breaks, pairs, sigma, tau = None, [], None, None, None
        if self.bonded:
            self._scan_bonds(O, self.t)
            breaks, self.breaks = self.breaks, []
            pairs = self.bond_pairs[self.intact].astype(np.int32)
            bonds = np.bincount(pairs.ravel(), minlength=self.n).astype(np.int32)
            sigma, tau = self.bond_sigma[self.intact].copy(), self.bond_tau[self.intact].copy()
        return DEMState(self.ids.copy(), pos[:, :d].copy(), vel[:, :d].copy(),
                        (ang[:, 2:3] if d == 2 else ang).copy(), self.radius.copy(), self.mass.copy(),
                        self.kind.copy(), bonds, breaks, force=force[:, :d].copy(), inertia=self.inertia.copy(),
                        bond_pairs=pairs, bond_sigma=sigma, bond_tau=tau)

    def worst_overlap(self):
        """(largest overlap / smaller radius, id_a, id_b) over the touching particle pairs."""
        O = self._use()
        worst = (0.0, -1, -1)
        for i in O.interactions:
            a, b = i.id1, i.id2
            if a >= self.n or b >= self.n or not i.isReal:
                continue
            ratio = i.geom.penetrationDepth / min(self.radius[a], self.radius[b])
            if ratio > worst[0]:
                worst = (ratio, a, b)
        return worst

    # ------------------------------------------------------------------ stepping
    def apply_fluid_coupling(self, c):
        self.coupling = c

    def _fluid_forces(self, vel):
        """(N, 3) force of the fluid for the coming step: the given force plus the drag
        β (u_f - v) at the velocity now, held over the step (no per-sub-step re-evaluation)."""
        f = np.zeros((self.n, 3))
        c = self.coupling
        if c is None:
            return f
        d = self.dim
        ids = np.asarray(c.id)
        f[ids, :d] = c.force + c.beta[:, None] * (c.u_fluid - vel[ids, :d])
        return f

    def _set_fluid_force(self, O, f):
        """The fluid's force on each particle [N], with the loads as YADE's permanent force (kept
        over steps)."""
        setter = O.forces.setPermF
        for i, fi in enumerate((f + self.load_force).tolist()):
            setter(i, fi)
        self.fluid_force = f

    def _place_loads(self, O, t):
        """The loads at time t (each shared equally by its particles, ramped linearly from 0 over
        `ramp` from `start`) into YADE's permanent forces; returns for how long from t [s] they
        stay as placed: 0 while one ramps (placed again at every step), inf once all are on."""
        if not self.loads:
            return math.inf
        self.load_force[:] = 0.0
        hold = math.inf
        touched = set()
        for ids, f, start, ramp in self.loads:
            scale = 0.0 if t < start else 1.0 if ramp <= 0.0 or t >= start + ramp else (t - start) / ramp
            if start <= t < start + ramp:
                hold = 0.0
            elif t < start:
                hold = min(hold, start - t)                  # seconds until it starts
            self.load_force[ids] += scale * f / ids.size
            touched.update(ids.tolist())
        setter = O.forces.setPermF
        for i in sorted(touched):
            setter(i, (self.fluid_force[i] + self.load_force[i]).tolist())
        return hold

    def advance(self, dt, n_sub):
        O = self._use()
        bodies = O.bodies
        vel = rows((bodies[i].state.vel for i in range(self.n)), self.n)
        f = self._fluid_forces(vel)
        self._set_fluid_force(O, f)
        self._run(dt / n_sub, n_sub)
        return self.ids.copy(), f[:, :self.dim] * dt

    def advance_steps(self, h, n):
        self.coupling = None
        O = self._use()
        if self.fluid_force.any():
            self._set_fluid_force(O, np.zeros((self.n, 3)))
        self._place_loads(O, self.t)
        self._run(h, n)
        self.steps_done = n

    def _half_kick(self, O, h, sign):
        """v += sign h/2 (F + m g)/m, ω += sign h/2 T/I on every particle (held components and
        spins excepted), with the forces and
        torques now in YADE's container (contacts and the fluid's permanent forces).  Between
        calls the particles carry the synchronised velocities v^n of velocity Verlet (as the
        reference engine reports them); YADE's integrator is leapfrog (v^{n+1/2} = v^{n-1/2} +
        h a^n), so a batch of steps starts half a kick back (sign -1) and ends half a kick on (+1):
        the same trajectory and velocities as the reference's half kicks."""
        if self.n == 0:
            return
        f, b = O.forces, O.bodies
        states = [b[i].state for i in range(self.n)]
        F = rows((f.f(i) for i in range(self.n)), self.n)
        T = rows((f.t(i) for i in range(self.n)), self.n)
        v = rows((st.vel for st in states), self.n)
        w = rows((st.angVel for st in states), self.n)
        a = (F / self.mass[:, None] + self.gravity) * self.free_v
        alpha = T / self.inertia[:, None] * self.free_w
        if self.damping > 0.0:
            # YADE's damping of the kick: a (1 - α sign(a (v + h a / 2))), with v the leapfrog
            # velocity half a step before a; here v^n back to v^{n-1/2}, or v^{N-1/2} on to v^N
            ahead = v if sign < 0 else v + 0.5 * h * a
            a = a * (1.0 - self.damping * np.sign(a * ahead))
            spin_ahead = w if sign < 0 else w + 0.5 * h * alpha
            alpha = alpha * (1.0 - self.damping * np.sign(alpha * spin_ahead))
        v += (sign * 0.5 * h) * a
        w += (sign * 0.5 * h) * alpha
        if self.dim == 2:
            v[:, 2] = 0.0
            w[:, :2] = 0.0
        for st, vi, wi in zip(states, v.tolist(), w.tolist()):
            st.vel = vi
            st.angVel = wi

    def _run(self, h, n):
        """n sub-steps of h [s] inside YADE.  Moving walls are placed at their exact position and
        velocity at the start of each stretch of steps over which their velocity is constant."""
        O = self._use()
        O.dt = h
        self._half_kick(O, h, -1.0)
        try:
            self._steps(O, h, n)
        finally:
            self._half_kick(O, h, +1.0)

    def _steps(self, O, h, n):
        t0 = self.t
        k = 0
        while k < n:
            t = t0 + k * h
            m = n - k
            for bid, c0, motion in self.walls:
                if type(motion) is Fixed:
                    continue
                st = O.bodies[bid].state
                disp = np.zeros(3)
                disp[:self.dim] = motion.displacement(t)
                vel = np.zeros(3)
                vel[:self.dim] = motion.velocity(t)
                st.pos = tuple(c0 + disp)
                st.vel = tuple(vel)
                m = min(m, self._constant_for(motion, t, h, n - k))
            hold = self._place_loads(O, t)
            if hold < math.inf:
                m = min(m, max(1, int(math.ceil(hold / h - 1e-9))))
            try:
                step = O.step              # measured: 9 us a step from a Python loop; O.run(m, True)
                hot = np.zeros(0, dtype=np.int64)      # waits ~40 ms for its thread however short the run
                if self.bonded:
                    m = min(m, model.BOND_SCAN_STEPS)
                    hot = self.hot
                for j in range(m):
                    step()
                    if hot.size:
                        self._scan_bonds(O, t + (j + 1) * h, hot)
                if self.bonded:
                    self._scan_bonds(O, t + m * h)
            except Exception as exc:      # YADE raises RuntimeError from its engines
                raise EngineError(f"yade engine failed at t = {t:.6g} s: {exc}",
                                  {"reason": "DEM engine failed", "engine": "yade", "message": str(exc),
                                   "time": t, "particles": []}) from exc
            k += m
        self.t = t0 + n * h

    @staticmethod
    def _constant_for(motion, t, h, left):
        """How many sub-steps from t the wall keeps its present velocity (at least 1)."""
        if type(motion) is not Linear:
            return 1
        edge = motion.start if t < motion.start else motion.stop if t < motion.stop else math.inf
        if not math.isfinite(edge):
            return left
        return max(1, min(left, int(math.ceil((edge - t) / h - 1e-9))))

    # ------------------------------------------------------------------ checkpoint
    def checkpoint(self):
        """The whole YADE scene (bodies, interactions with their contact histories, engines) as
        YADE serialises it, the time, and the contact forces and torques at the present
        positions, which the next kick needs and YADE does not serialise (evaluating them again
        would add a second shear increment)."""
        O = self._use()
        f = O.forces
        force = rows((f.f(i) for i in range(self.n)), self.n) - self.fluid_force
        torque = rows((f.t(i) for i in range(self.n)), self.n)
        return {"scene": np.frombuffer(O.sceneToString(), dtype=np.uint8).copy(), "t": self.t, "timestep": O.dt,
                "force": force, "torque": torque, "bond_intact": self.intact.astype(np.int8),
                "bond_sigma": self.bond_sigma.copy(), "bond_tau": self.bond_tau.copy(),
                "bond_ratio": self.bond_ratio.copy(), "bond_hot": self.hot.copy()}

    def restore(self, data):
        O = self._use()
        O.stringToScene(np.asarray(data["scene"], dtype=np.uint8).tobytes())
        if O.thisScene != self.sid:
            raise EngineError("yade engine: the restored scene did not replace this adapter's own",
                              {"reason": "DEM engine failed", "engine": "yade", "time": self.t, "particles": []})
        self.t = float(data["t"])
        O.dt = float(data["timestep"])
        self.coupling = None
        self.fluid_force = np.zeros((self.n, 3))     # YADE does not serialise permanent forces
        self.load_force = np.zeros((self.n, 3))      # (the loads are placed again at the next step)
        if "bond_intact" in data:
            self.intact = np.asarray(data["bond_intact"]).astype(bool)
            self.bond_sigma = np.asarray(data["bond_sigma"], float).copy()
            self.bond_tau = np.asarray(data["bond_tau"], float).copy()
            self.bond_ratio = np.asarray(data["bond_ratio"], float).copy()
            self.hot = np.asarray(data["bond_hot"], dtype=np.int64).copy()
            self.breaks = []
        f = O.forces
        for i, (fi, ti) in enumerate(zip(np.asarray(data["force"], float), np.asarray(data["torque"], float))):
            f.addF(i, fi.tolist())
            f.addT(i, ti.tolist())

    def finalize(self):
        if self.sid is not None and _YADE is not None:
            O = self._use()
            O.resetThisScene()
            self.sid = None
