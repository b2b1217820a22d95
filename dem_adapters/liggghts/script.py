"""The LIGGGHTS input for a scene's DEM section (the same dict the reference engine takes,
coupler/scene/dem.py): a data file with the particles, the input commands, the wall meshes
(STL) and the walls' prescribed motions.  Pure Python: nothing here needs LIGGGHTS.

The contact is the reference DEM's linear model (PAPER.md §3, dem_adapters/reference/terms.py)
written as LIGGGHTS' `hooke/stiffness` with `absolute_damping on`, per atom-type pair:
- particle pair (blocks a, b): k_n = k_n,a k_n,b / (k_n,a + k_n,b) (springs in series), k_t the
  same with k_s; dashpots γ_n = (β_n,a + β_n,b) √(m_eff k_n), γ_t = (β_s,a + β_s,b) √(m_eff k_t)
  with m_eff = m_a m_b / (m_a + m_b) [N s/m]; friction min(μ_a, μ_b);
- particle–wall: the particle's own k_n, k_s, γ = 2 β √(m k) and min(μ, μ_wall).
Each particle block is one atom type (its particles share radius and density, so the absolute
dashpot of a type pair is exact) and each wall another, so that every pair gets its friction.

Known differences from the reference engine (docs/engines.md): LIGGGHTS limits the tangential
force by μ |F_n| with the normal dashpot included (the reference: μ k_n δ, the elastic part), and
it rotates the tangential spring by projecting it on the new contact plane (the reference keeps its
magnitude), a difference of order (Δθ)² per step; a 2D scene runs as spheres in a `dimension 2`
box of unit thickness with our disc masses, so their moment of inertia is 0.4 m r² (LIGGGHTS'
spheres), not the disc's 0.5 m r².
"""
import math

import numpy as np

from dem_adapters.blocks import particle_mass, refuse_for_engine

BIG = 1e30


def _f(x):
    """A float as LIGGGHTS reads it back to the last bit."""
    return repr(float(x))


def _series(a, b):
    return a * b / (a + b) if a + b > 0.0 else 0.0


def refuse_unsupported(section):
    """DEMInputError naming the first scene key this backend cannot run."""
    refuse_for_engine(section, "liggghts", ("fixed", "linear"), "LIGGGHTS 3.8 (public) has no breakable granular bonds")


def box(section):
    """(lo, hi) of the LIGGGHTS box, 3 components: the scene's DEM domain, grown to hold every
    moving wall mesh over the run (LIGGGHTS stops when a mesh leaves its box; the adapter checks
    the particles against the scene's domain itself); a 2D scene is one metre thick in z
    (periodic), so that forces and masses are per metre as in the reference engine."""
    dim = section["dim"]
    lo = np.zeros(3)
    hi = np.zeros(3)
    lo[:dim] = section["domain"]["min"]
    hi[:dim] = section["domain"]["max"]
    if dim == 2:
        lo[2], hi[2] = -0.5, 0.5
    end = float(section.get("time_end", 0.0))
    span = hi - lo
    for motion in motions(section):
        k = int(motion[0][4:])
        corners = _corners(section["walls"][k], section, lo, hi)
        for t in (motion[2], min(motion[3], end)):
            moved = corners + wall_offset(motion, t)
            lo = np.minimum(lo, moved.min(axis=0) - 0.01 * span)
            hi = np.maximum(hi, moved.max(axis=0) + 0.01 * span)
    if dim == 2:
        lo[2], hi[2] = -0.5, 0.5
    return lo, hi


def _corners(wall, section, lo, hi):
    """The four corners (4, 3) of a wall's mesh rectangle (wall_stl) in a box lo..hi."""
    dim = section["dim"]
    span = float(np.linalg.norm(hi - lo))
    c = np.zeros(3)
    c[:dim] = wall["centre"]
    a1 = np.zeros(3)
    a1[:dim] = wall["axis"]
    a1 /= np.linalg.norm(a1)
    l1 = min(wall.get("half_length", BIG), 2.0 * span)
    if dim == 2:
        a2, l2 = np.array([0.0, 0.0, 1.0]), 0.5 * (hi[2] - lo[2])
    else:
        a2 = np.asarray(wall["axis2"], float) / np.linalg.norm(wall["axis2"])
        l2 = min(wall.get("half_length2", BIG), 2.0 * span)
    return np.array([c - l1 * a1 - l2 * a2, c + l1 * a1 - l2 * a2, c + l1 * a1 + l2 * a2, c - l1 * a1 + l2 * a2])


def data_file(section):
    """(text of the read_data file, ids (N,), radius (N,), mass (N,), v (N, 3)): tag = id + 1."""
    dim = section["dim"]
    lo, hi = box(section)
    rows, ids, radius, mass, vel = [], [], [], [], []
    start = 0
    for t, blk in enumerate(section["particles"], start=1):
        x = np.asarray(blk["x"], float)
        n = x.shape[0]
        x3 = np.zeros((n, 3))
        x3[:, :dim] = x
        v3 = np.zeros((n, 3))
        if blk.get("v") is not None:
            v3[:, :dim] = np.broadcast_to(np.asarray(blk["v"], float), (n, dim))
        for i in range(n):
            rows.append(f"{start + i + 1} {t} {_f(2.0 * blk['radius'])} {_f(blk['density'])} "
                        f"{_f(x3[i, 0])} {_f(x3[i, 1])} {_f(x3[i, 2])}")
        ids.append(np.arange(start, start + n))
        radius.append(np.full(n, float(blk["radius"])))
        mass.append(np.full(n, particle_mass(dim, blk["radius"], blk["density"])))
        vel.append(v3)
        start += n
    ntypes = len(section["particles"]) + len(section.get("walls", []))
    text = ["LIGGGHTS data file written by sphdem", "", f"{start} atoms", f"{ntypes} atom types", "",
            f"{_f(lo[0])} {_f(hi[0])} xlo xhi", f"{_f(lo[1])} {_f(hi[1])} ylo yhi", f"{_f(lo[2])} {_f(hi[2])} zlo zhi",
            "", "Atoms", ""] + rows + [""]
    return ("\n".join(text), np.concatenate(ids), np.concatenate(radius), np.concatenate(mass),
            np.concatenate(vel))


def pair_tables(section):
    """Per atom-type pair tables (ntypes x ntypes, row-major) of k_n, k_t, γ_n, γ_t [N/m, N s/m]
    and friction, as the module docstring says."""
    dim = section["dim"]
    blocks = section["particles"]
    walls = section.get("walls", [])
    nb, nt = len(blocks), len(blocks) + len(walls)
    kn, kt, gn, gt = (np.zeros((nt, nt)) for _ in range(4))
    mu = np.full((nt, nt), 0.5)
    m = [particle_mass(dim, b["radius"], b["density"]) for b in blocks]
    for a in range(nb):
        A = blocks[a]
        for b in range(nb):
            B = blocks[b]
            meff = m[a] * m[b] / (m[a] + m[b])
            kn[a, b] = _series(A["kn"], B["kn"])
            kt[a, b] = _series(A["ks"], B["ks"])
            gn[a, b] = (A.get("beta_n", 0.0) + B.get("beta_n", 0.0)) * math.sqrt(meff * kn[a, b])
            gt[a, b] = (A.get("beta_s", 0.0) + B.get("beta_s", 0.0)) * math.sqrt(meff * kt[a, b])
            mu[a, b] = min(A["mu"], B["mu"])
        for w, wall in enumerate(walls):
            c = nb + w
            kn[a, c] = kn[c, a] = A["kn"]
            kt[a, c] = kt[c, a] = A["ks"]
            gn[a, c] = gn[c, a] = 2.0 * A.get("beta_n", 0.0) * math.sqrt(m[a] * A["kn"])
            gt[a, c] = gt[c, a] = 2.0 * A.get("beta_s", 0.0) * math.sqrt(m[a] * A["ks"])
            wm = wall.get("friction", math.inf)
            mu[a, c] = mu[c, a] = min(A["mu"], wm if math.isfinite(wm) else A["mu"])
    for c in range(nb, nt):                   # wall-wall entries are never used but must be valid
        for d in range(nb, nt):
            kn[c, d], kt[c, d] = 1.0, 1.0
    return {"kn": kn, "kt": kt, "gamman_abs": gn, "gammat_abs": gt, "coefficientFriction": mu}


def _plane_primitive(wall, dim):
    """('xplane'|'yplane'|'zplane', offset) for an unbounded axis-aligned wall, else None."""
    if wall.get("half_length", BIG) < BIG or (dim == 3 and wall.get("half_length2", BIG) < BIG):
        return None
    a1 = np.zeros(3)
    a1[:dim] = wall["axis"]
    if dim == 3:
        a2 = np.zeros(3)
        a2[:3] = wall["axis2"]
        normal = np.cross(a1, a2)
    else:
        normal = np.array([-a1[1], a1[0], 0.0])
    normal /= np.linalg.norm(normal)
    k = int(np.argmax(np.abs(normal)))
    if abs(abs(normal[k]) - 1.0) > 1e-12:
        return None
    return "xyz"[k] + "plane", float(np.asarray(wall["centre"], float)[k])


def wall_stl(wall, section):
    """ASCII STL of a finite wall: a rectangle of two triangles (3D), or a 2D segment extruded over
    the box's z thickness; an unbounded wall not along an axis is cut to the domain."""
    lo = np.zeros(3)
    hi = np.zeros(3)
    dim = section["dim"]
    lo[:dim], hi[:dim] = section["domain"]["min"], section["domain"]["max"]
    if dim == 2:
        lo[2], hi[2] = -0.5, 0.5
    p = _corners(wall, section, lo, hi)
    if dim == 3:
        a2 = np.asarray(wall["axis2"], float)
    else:
        a2 = np.array([0.0, 0.0, 1.0])
    a1 = np.zeros(3)
    a1[:dim] = wall["axis"]
    n = np.cross(a1, a2)
    n /= np.linalg.norm(n)
    out = [f"solid {wall['name']}"]
    for tri in ((p[0], p[1], p[2]), (p[0], p[2], p[3])):
        out.append(f"  facet normal {_f(n[0])} {_f(n[1])} {_f(n[2])}")
        out.append("    outer loop")
        for q in tri:
            out.append(f"      vertex {_f(q[0])} {_f(q[1])} {_f(q[2])}")
        out.append("    endloop")
        out.append("  endfacet")
    out.append(f"endsolid {wall['name']}")
    return "\n".join(out) + "\n"


def motions(section):
    """[(mesh fix id, velocity (3), start, stop)] of the linearly moving walls."""
    dim = section["dim"]
    out = []
    for k, w in enumerate(section.get("walls", [])):
        m = w.get("motion") or {"type": "fixed"}
        if m["type"] == "linear":
            u = np.zeros(3)
            u[:dim] = m["velocity"]
            out.append((f"wall{k}", u, float(m.get("start", 0.0)), float(m.get("stop", math.inf))))
    return out


def wall_offset(motion, t):
    """Displacement [m] of a linearly moving wall at time t (from its scene position)."""
    _, u, start, stop = motion
    return u * max(0.0, min(t, stop) - start)


MODEL = "model hooke/stiffness tangential history"
SETTINGS = "tangential_damping on absolute_damping on"   # a wall takes them after its geometry


def settings(section):
    """The model's settings; `limitForce on` (the normal force never attractive) for a section
    with attractive_normal_force False, as the reference's no_pull (terms.linear_contact)."""
    return SETTINGS + ("" if section.get("attractive_normal_force", True) else " limitForce on")


def model_words(section):
    return f"{MODEL} {settings(section)}"


def commands(section, data_path, stl_paths, dt, t=0.0, restart_path=None):
    """The input commands: the box and atoms (read_data, or read_restart to continue), the contact
    tables, walls (meshes at their positions at time t), integration, gravity and the time step.
    stl_paths: wall index -> STL path for the walls that are meshes."""
    dim = section["dim"]
    tables = pair_tables(section)
    nt = tables["kn"].shape[0]
    cmd = []
    if restart_path is None:
        cmd += ["units si", f"dimension {dim}", "atom_style granular", "atom_modify map array sort 0 0.0",
                "boundary f f " + ("p" if dim == 2 else "f"), "newton off", "communicate single vel yes",
                f"read_data {data_path}"]
    else:
        cmd += [f"read_restart {restart_path}", "newton off", "communicate single vel yes"]
    rmax = max(b["radius"] for b in section["particles"])
    cmd += [f"neighbor {_f(0.5 * rmax)} bin", "neigh_modify delay 0", "thermo 0",
            f"pair_style gran {model_words(section)}", "pair_coeff * *"]
    for name, tab in tables.items():
        cmd.append(f"fix m_{name} all property/global {name} peratomtypepair {nt} "
                   + " ".join(repr(float(v)) for v in tab.ravel()))
    cmd.append(f"timestep {_f(dt)}")
    meshes = []
    nb = len(section["particles"])
    moving = {m[0]: m for m in motions(section)}
    for k, w in enumerate(section.get("walls", [])):
        wtype = nb + k + 1
        if k in stl_paths:
            shift = wall_offset(moving[f"wall{k}"], t) if f"wall{k}" in moving else np.zeros(3)
            cmd.append(f"fix wall{k} all mesh/surface file {stl_paths[k]} type {wtype} "
                       f"move {_f(shift[0])} {_f(shift[1])} {_f(shift[2])}")
            meshes.append(f"wall{k}")
        else:
            plane, off = _plane_primitive(w, dim)
            cmd.append(f"fix wallp{k} all wall/gran {MODEL} primitive type {wtype} {plane} {_f(off)} {settings(section)}")
    if meshes:
        cmd.append(f"fix walls all wall/gran {MODEL} mesh n_meshes {len(meshes)} meshes {' '.join(meshes)} {settings(section)}")
    cmd.append("fix integrate all nve/sphere")
    g = section.get("gravity")
    if g is not None and np.any(np.asarray(g, float) != 0.0):
        g3 = np.zeros(3)
        g3[:dim] = g
        mag = float(np.linalg.norm(g3))
        cmd.append(f"fix gravity all gravity {_f(mag)} vector {_f(g3[0] / mag)} {_f(g3[1] / mag)} {_f(g3[2] / mag)}")
    if dim == 2:
        cmd.append("fix plane all enforce2d")
    return cmd


def mesh_walls(section):
    """Indices of the walls LIGGGHTS gets as meshes (finite, or unbounded but not along an axis)."""
    dim = section["dim"]
    return [k for k, w in enumerate(section.get("walls", [])) if _plane_primitive(w, dim) is None]
