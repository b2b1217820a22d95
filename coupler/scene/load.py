"""Loading a scene: YAML + `extends:` + `--set` overrides -> resolved scene -> solver inputs.

`load_scene(path, overrides)` returns the resolved scene dict (every key filled, see
coupler/schema.py).  `check_scene` and `build_fluid_problem(scene)` (which turns it into the SPH
solver's inputs) check what needs the whole scene: blocks inside the domain, fluid overlapping
walls, an empty scene, periodic axes long enough; the fixed-dt check is coupler.run.fluid_part.check_fixed_dt.
"""
import copy
import os
import re

import numpy as np
import yaml

from coupler.scene.dem import check_dem_scene, engine_keys_match_the_engine, has_dem
from coupler.scene.derived import coupling_h, gravity, pressure_form, sound_speed, sph_h, wall_layers
from coupler.scene.schema import SceneError, check_motion, motion_params, resolve
from sph import geometry
from sph.solver import SPHConfig, WallBlock


class _StrictLoader(yaml.SafeLoader):
    """YAML's safe loader that refuses a key given twice in one mapping (plain YAML keeps the last)."""


def _mapping_without_duplicates(loader, node, deep=False):
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(None, None, f"key {key!r} is given twice (lines "
                                                    f"{seen[key] + 1} and {key_node.start_mark.line + 1})",
                                                    key_node.start_mark)
        seen[key] = key_node.start_mark.line
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping_without_duplicates)


def _read_yaml(path):
    try:
        with open(path, encoding="utf-8") as fh:
            data = yaml.load(fh, Loader=_StrictLoader)
    except FileNotFoundError:
        raise SceneError(f"scene file {path!r} does not exist.") from None
    except IsADirectoryError:
        raise SceneError(f"scene file {path!r} is a folder, not a YAML file.") from None
    except PermissionError:
        raise SceneError(f"scene file {path!r} cannot be read (permission denied).") from None
    except UnicodeDecodeError as exc:
        raise SceneError(f"scene file {path!r} is not UTF-8 text (byte {exc.start}: {exc.reason}); a scene is a "
                         "YAML text file.") from None
    except yaml.YAMLError as exc:
        raise SceneError(f"scene file {path!r} is not valid YAML: {exc}") from None
    except (OSError, ValueError) as exc:
        raise SceneError(f"scene file {path!r} cannot be read: {exc}") from None
    return {} if data is None else data


def _merge(base, over):
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def read_raw(path, _seen=()):
    """The raw mapping of a scene file with its `extends:` chain applied (later files win)."""
    path = os.path.abspath(path)
    if path in _seen:
        raise SceneError(f"scene key 'extends': {path!r} extends itself (cycle {list(_seen)}).")
    raw = _read_yaml(path)
    if not isinstance(raw, dict):
        raise SceneError(f"scene file {path!r}: expected a mapping of keys at the top level.")
    parent = raw.pop("extends", None)
    if parent is not None:
        if not isinstance(parent, str):
            raise SceneError(f"scene key 'extends': got {parent!r}; expected a file path.")
        base = read_raw(os.path.join(os.path.dirname(path), parent), _seen + (path,))
        raw = _merge(base, raw)
    return raw


def _override_path(item, key):
    """'a.b[2].c' -> ['a', 'b', 2, 'c']."""
    parts = []
    for name in key.strip().split("."):
        m = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)", name)
        if not m:
            raise SceneError(f"--set {item!r}: '{name}' is not a key (expected name or name[index]).")
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return parts


def apply_overrides(raw, overrides):
    """Apply `key.path=value` strings (value parsed as YAML; list items as `blocks[0].key`) to a
    raw scene mapping."""
    raw = copy.deepcopy(raw)
    for item in overrides or ():
        if "=" not in item:
            raise SceneError(f"--set {item!r}: expected key.path=value, e.g. sph.dx=0.002.")
        key, text = item.split("=", 1)
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            raise SceneError(f"--set {item!r}: the value {text!r} is not valid YAML "
                             "(numbers, true/false, [lists] or {mappings}).") from None
        node = raw
        parts = _override_path(item, key)
        for p, nxt in zip(parts[:-1], parts[1:]):
            if isinstance(p, int):
                if not isinstance(node, list) or p >= len(node):
                    raise SceneError(f"--set {item!r}: index [{p}] does not exist (the list has "
                                     f"{len(node) if isinstance(node, list) else 0} items).")
                node = node[p]
            else:
                if not isinstance(node, dict):
                    raise SceneError(f"--set {item!r}: '{p}' is not inside a section.")
                node = node.setdefault(p, [] if isinstance(nxt, int) else {})
            if not isinstance(node, (dict, list)):
                raise SceneError(f"--set {item!r}: '{p}' is not a section or list.")
        last = parts[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                raise SceneError(f"--set {item!r}: index [{last}] does not exist.")
        elif not isinstance(node, dict):
            raise SceneError(f"--set {item!r}: '{last}' is not inside a section.")
        node[last] = value
    return raw


def load_scene(path, overrides=()):
    raw = read_raw(path)
    for item in overrides or ():
        if item.split("=", 1)[0].strip() == "extends":
            raise SceneError(f"--set {item!r}: 'extends' cannot be overridden (it is read with the scene file); "
                             "write a scene file that extends the other one instead.")
    scene = resolve(apply_overrides(raw, overrides))
    check_loaded(scene)
    return scene


def check_loaded(scene):
    """The whole-scene checks of a resolved scene (check_scene), then its size budget
    (coupler.scene.budget: particle counts and memory before anything is allocated)."""
    from coupler.scene import budget, quality
    scene["extends"] = None
    quality.apply(scene)
    check_scene(scene)
    budget.check_budget(scene)


def report_kinds():
    """report type -> the scene kind whose run writes it (the report registry, coupler/reports)."""
    from coupler import reports
    return reports.kinds()


# report type -> (index key, the scene list it indexes)
REPORT_INDICES = {"tension_test": (("structure", "dem_structures"), ("grip", "dem_constraints")),
                  "cantilever": (("structure", "dem_structures"), ("load", "dem_loads")),
                  "structure_failure": (("structure", "dem_structures"),),
                  "elastic_gate": (("probe", "dem_probes"),), "packed_bed": (("bed", "dem_particles"),)}
NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}")


def scene_kind(scene):
    """fluid | dem | coupled: which run the scene makes (coupler.cli.make_run)."""
    if has_dem(scene):
        return "coupled" if scene["fluid_blocks"] else "dem"
    return "fluid"


def _check_report(scene):
    rep = scene["report"]
    kinds = report_kinds()
    kind = kinds.get(rep["type"])
    if kind is None:
        return
    if kind != scene_kind(scene):
        allowed = sorted(k for k, v in kinds.items() if v == scene_kind(scene))
        raise SceneError(f"scene key 'report.type': got {rep['type']!r}, a report of {kind} scenes; this is a "
                         f"{scene_kind(scene)} scene, whose reports are: none, {', '.join(allowed)}.")
    if rep["type"] == "dam_break_front" and rep["column_width"] is None:
        raise SceneError("scene key 'report.column_width' is required by report.type dam_break_front: the initial "
                         "column width a [m] of the surge-front scaling Z* = z/a, T* = t sqrt(2g/a).")
    if rep["type"] == "two_phase_dam_break" and rep["reference_run"] is not None and \
            not os.path.isdir(rep["reference_run"]):
        raise SceneError(f"scene key 'report.reference_run': got {rep['reference_run']!r}; it must be the output "
                         "folder of a finished fluid-only dam break (run it first), or left out.")
    if rep["type"] == "restitution":
        _check_restitution(scene)
    for key, where in REPORT_INDICES.get(rep["type"], ()):
        n = len(scene[where])
        if not 0 <= rep[key] < n:
            raise SceneError(f"scene key 'report.{key}': got {rep[key]}; report.type {rep['type']} needs an index "
                             f"into {where}, which has {n} entr{'y' if n == 1 else 'ies'} (allowed 0..{n - 1}).")


def _check_restitution(scene):
    """report.type restitution reads e and the contact time from two particles' free flight: two
    dem_particles blocks of one listed particle each, one damping ratio, nothing else to touch
    and no gravity (coupler/reports/dem.py, restitution)."""
    blocks = scene["dem_particles"]
    single = [b.get("arrangement") == "list" and len(b.get("positions") or []) == 1 for b in blocks]
    if len(blocks) != 2 or not all(single):
        raise SceneError(f"scene key 'dem_particles': got {len(blocks)} block(s); report.type restitution needs exactly "
                         "two, each `arrangement: list` with one position (the two particles that meet).")
    if blocks[0]["damping_normal"] != blocks[1]["damping_normal"]:
        raise SceneError(f"scene key 'dem_particles[1].damping_normal': got {blocks[1]['damping_normal']!r}; report.type "
                         f"restitution compares with one damping ratio: give both blocks {blocks[0]['damping_normal']!r}.")
    if np.any(gravity(scene) != 0.0) or scene["dem_structures"] or scene["dem_walls"]:
        raise SceneError("scene key 'report.type': restitution reads the contact from the particles' free flight "
                         "before and after it, so the scene needs gravity [0, 0] and no dem_structures or dem_walls.")


MAX_FRAMES = 100000


class SceneWarning(UserWarning):
    """A scene that runs, but not as its author may expect (printed by the command line)."""


def _check_time_and_output(scene):
    tm, out = scene["time"], scene["output"]
    if tm["cfl"] > 1.0:
        raise SceneError(f"scene key 'time.cfl': got {tm['cfl']:g}; allowed 0 < cfl <= 1 (explicit SPH is unstable "
                         "above 1; 0.2-0.3 is usual).")
    for key in ("force_factor", "viscous_factor"):
        if tm[key] > 1.0:
            raise SceneError(f"scene key 'time.{key}': got {tm[key]:g}; allowed 0 < {key} <= 1.")
    for key in ("every", "checkpoint_every"):
        n = tm["end"] / out[key]
        if n > MAX_FRAMES:
            raise SceneError(f"scene key 'output.{key}': got {out[key]:g} s, {n:.3g} files to time.end = "
                             f"{tm['end']:g} s; at most {MAX_FRAMES} are allowed (use a larger interval).")
    late = [t for t in out["snapshots"] if t > tm["end"] * (1 + 1e-12)]
    if late:
        # a warning, not an error: shortening a run with --set time.end=... is common
        import warnings
        warnings.warn(f"scene key 'output.snapshots': {late} lie after time.end = {tm['end']:g} s and will not be "
                      "written.", SceneWarning, stacklevel=2)
    for k, per in enumerate(scene["domain"]["periodic"] or []):
        axis = "xyz"[k]
        for i, w in enumerate(scene["walls"]):
            closed = [f for f in (f"{axis}-", f"{axis}+") if f not in w["open"]]
            if per and w["type"] == "tank" and closed:
                raise SceneError(f"scene key 'walls[{i}].open' ({w['name']}): axis {axis} is periodic "
                                 f"(domain.periodic), but the tank closes its faces {closed}; add them to open.")


def check_scene(scene):
    """Checks that need the whole scene (after types and ranges are known to be right)."""
    dim = scene["dim"]
    if not NAME_RE.fullmatch(scene["name"]):
        raise SceneError(f"scene key 'name': got {scene['name'][:60]!r}{'...' if len(scene['name']) > 60 else ''}; "
                         "a name is 1-100 letters, digits, '_', '.' or '-', starting with a letter or digit (it "
                         "names the run's files inside the output folder).")
    _check_report(scene)
    _check_time_and_output(scene)
    engine_keys_match_the_engine(scene)
    hdx = scene["sph"]["h_over_dx"]
    if not 1.0 <= hdx <= 3.0:
        raise SceneError(f"scene key 'sph.h_over_dx': got {hdx:g}; allowed 1 <= h/dx <= 3 (the kernel support 2h "
                         "must hold several spacings; above 3 the neighbour count and cost explode).")
    lo = np.asarray(scene["domain"]["min"], float)
    hi = np.asarray(scene["domain"]["max"], float)
    if np.any(hi <= lo):
        raise SceneError(f"scene key 'domain': max {hi.tolist()} must exceed min {lo.tolist()} on every axis.")
    if scene["fluid_blocks"] and scene["sph"]["dx"] is None:
        raise SceneError("scene key 'sph.dx' is required: a scene with fluid_blocks needs the particle spacing [m].")
    if scene["probes"] and not scene["fluid_blocks"]:
        raise SceneError(f"scene key 'probes[0]' ({scene['probes'][0]['name']}): fluid probes read the SPH fluid, "
                         "and this scene has no fluid_blocks; probe DEM particles with dem_probes.")
    if has_dem(scene):
        check_dem_scene(scene)
        if not scene["fluid_blocks"] and not scene["walls"]:
            return                      # a pure DEM scene: nothing of the SPH sections is used
        _check_coupling(scene)          # fluid + DEM: the coupling keys, then the fluid checks below
    if not scene["fluid_blocks"] and not scene["walls"]:
        raise SceneError("the scene is empty: it has no fluid_blocks, walls, dem_particles or dem_structures; "
                         "add at least one fluid block or DEM block.")
    if not scene["fluid_blocks"]:
        raise SceneError("scene key 'fluid_blocks': empty; an SPH scene needs at least one fluid block.")
    dx = scene["sph"]["dx"]
    if dx is None:
        raise SceneError("scene key 'sph.dx' is required: a scene with fluid_blocks needs the particle spacing [m].")
    band = scene["stability"]["density_band"]
    if not (0 < band[0] < 1 < band[1]):
        raise SceneError(f"scene key 'stability.density_band': got {band}; need 0 < low < 1 < high.")
    if scene["output"]["front_axis"] >= dim:
        raise SceneError(f"scene key 'output.front_axis': got {scene['output']['front_axis']}; allowed 0..{dim - 1}.")
    for i, b in enumerate(scene["fluid_blocks"]):
        key = f"fluid_blocks[{i}] ({b['name']})"
        bl, bh = np.asarray(b["min"]), np.asarray(b["max"])
        if np.any(bh - bl < dx * (1 - 1e-9)):
            raise SceneError(f"scene key '{key}': box {bl.tolist()} .. {bh.tolist()} is thinner than one "
                             f"particle spacing sph.dx = {dx} m on some axis.")
        if np.any(bl < lo - 1e-12) or np.any(bh > hi + 1e-12):
            raise SceneError(f"scene key '{key}': box {bl.tolist()} .. {bh.tolist()} lies outside the domain "
                             f"{lo.tolist()} .. {hi.tolist()}; enlarge 'domain' or move the block.")
    h = scene["sph"]["h_over_dx"] * dx
    for k, per in enumerate(scene["domain"]["periodic"] or []):
        need = 2.5 * 2 * h   # 5 cells of size h (sph/cell_list.Grid with split = 2)
        if per and hi[k] - lo[k] < need:
            raise SceneError(f"scene key 'domain.max[{k}]': the periodic axis {k} is {hi[k] - lo[k]:.6g} m long; "
                             f"it must be at least 2.5 kernel supports = {need:.6g} m (h = {h:.4g} m).")
    for i, w in enumerate(scene["walls"]):
        key = f"walls[{i}]"
        for k in range(dim):
            if w["max"][k] <= w["min"][k]:
                raise SceneError(f"scene key '{key}.max[{k}]' ({w['name']}): got {w['max'][k]}; it must exceed "
                                 f"min[{k}] = {w['min'][k]}.")
        check_motion(key, w["name"], w["motion"])
    _check_probes(scene, lo, hi)


PROBE_KEYS = {"pressure": ("point",), "level": ("start", "end"), "force": ("start", "end", "normal")}


def _check_probes(scene, lo, hi):
    """Each fluid probe has the keys its type needs, inside the domain; a level line is vertical,
    a force face is 2D and its normal is across it."""
    dim = scene["dim"]
    names = set()
    for i, pr in enumerate(scene["probes"]):
        key = f"probes[{i}] ({pr['name']})"
        if pr["name"] in names:
            raise SceneError(f"scene key '{key}.name': {pr['name']!r} is used twice; probe names name the columns "
                             "of probes.csv.")
        names.add(pr["name"])
        for k in PROBE_KEYS[pr["type"]]:
            if pr[k] is None:
                raise SceneError(f"scene key '{key}.{k}': required for a {pr['type']} probe "
                                 f"({', '.join(PROBE_KEYS[pr['type']])}).")
        for k in ("point", "start", "end"):
            if pr[k] is not None and (np.any(np.asarray(pr[k]) < lo - 1e-12) or np.any(np.asarray(pr[k]) > hi + 1e-12)):
                raise SceneError(f"scene key '{key}.{k}': {pr[k]} lies outside the domain {lo.tolist()} .. "
                                 f"{hi.tolist()}.")
        if pr["type"] == "pressure":
            continue
        a, b = np.asarray(pr["start"], float), np.asarray(pr["end"], float)
        along = b - a
        if np.linalg.norm(along) == 0.0:
            raise SceneError(f"scene key '{key}.end': equals start {pr['start']}; the probe needs two distinct points.")
        if pr["type"] == "level" and (np.any(along[:dim - 1] != 0.0) or along[dim - 1] <= 0.0):
            raise SceneError(f"scene key '{key}.end': {pr['end']}; a level probe's line goes straight up from "
                             f"start {pr['start']} (same horizontal coordinates, higher {'yz'[dim - 2]}).")
        if pr["type"] == "force":
            if dim != 2:
                raise SceneError(f"scene key '{key}.type': force probes integrate the pressure over a face "
                                 "segment, in 2D only; in 3D use pressure probes on the face.")
            n = np.asarray(pr["normal"], float)
            if np.linalg.norm(n) == 0.0 or abs(float(n @ along)) > 1e-9 * np.linalg.norm(n) * np.linalg.norm(along):
                raise SceneError(f"scene key '{key}.normal': {pr['normal']}; it must be a non-zero vector "
                                 f"perpendicular to the face start..end {pr['start']} .. {pr['end']}.")


def _check_coupling(scene):
    cp = scene["coupling"]
    if not cp["voidage_min"] < 1.0:
        raise SceneError(f"scene key 'coupling.voidage_min': got {cp['voidage_min']}; allowed 0 < voidage_min < 1.")
    if cp["lubrication_min_gap"] >= cp["lubrication_cutoff"]:
        raise SceneError(f"scene key 'coupling.lubrication_min_gap': got {cp['lubrication_min_gap']}; it must be below "
                         f"coupling.lubrication_cutoff = {cp['lubrication_cutoff']}.")
    if not scene["fluid_blocks"]:
        raise SceneError("scene key 'fluid_blocks': empty; a scene with SPH walls and DEM blocks needs fluid "
                         "(remove 'walls' for a DEM-only scene).")
    h = scene["sph"]["h_over_dx"] * (scene["sph"]["dx"] or 0.0)
    hc = cp["smoothing_length"]
    if hc != "auto" and hc < h * (1 - 1e-12):
        raise SceneError(f"scene key 'coupling.smoothing_length': got {hc:g} m; it must be at least the SPH h = "
                         f"{h:.4g} m (or 'auto' = h).")
    hc = coupling_h(scene)
    lo, hi = scene["domain"]["min"], scene["domain"]["max"]
    for k, per in enumerate(scene["domain"]["periodic"] or []):
        if per and hi[k] - lo[k] < 2.5 * 2 * hc:
            raise SceneError(f"scene key 'coupling.smoothing_length': h_c = {hc:.4g} m needs a periodic axis {k} of at "
                             f"least 2.5 coupling supports = {5 * hc:.4g} m (the domain has {hi[k] - lo[k]:.4g} m).")
        held = any(set(c["fix"]) >= set("xyz"[:scene["dim"]]) for c in scene["dem_constraints"])
        if per and scene["dem_particles"] and not held:
            raise SceneError(f"scene key 'domain.periodic': the reference DEM has no periodic boundaries, so free "
                             f"dem_particles cannot cross periodic axis {k}; hold them (dem_constraints) or close "
                             "the axis with walls.")
    r_max = max([s_["radius"] for s_ in scene["dem_structures"]] or [0.0])
    if cp["structure_inside_radius"] * r_max > 2.0 * h:
        raise SceneError(f"scene key 'coupling.structure_inside_radius': {cp['structure_inside_radius']:g} x the "
                         f"structure radius {r_max:g} m exceeds the SPH kernel support 2h = {2 * h:.4g} m; allowed "
                         f"<= {2 * h / r_max:.3g}.")


def build_fluid_problem(scene):
    """(SPHConfig, fluid positions, densities, velocities, wall blocks) for a resolved scene."""
    dim = scene["dim"]
    sph, fl, tm = scene["sph"], scene["fluid"], scene["time"]
    dx, h = sph["dx"], sph_h(scene)
    g = gravity(scene)
    periodic = tuple(scene["domain"]["periodic"] or [False] * dim)
    c = sound_speed(scene)
    cfg = SPHConfig(dim=dim, dx=dx, h=h, domain_lo=np.asarray(scene["domain"]["min"], float),
                    domain_hi=np.asarray(scene["domain"]["max"], float), periodic=periodic,
                    rho0=fl["density"], sound_speed=c, gamma=fl["gamma"], mu=fl["viscosity"], gravity=g,
                    background_pressure=fl["background_pressure"],
                    kernel=sph["kernel"], viscosity=sph["viscosity"], artificial_alpha=sph["artificial_viscosity"],
                    pressure_form=pressure_form(scene),
                    clump=sph["anticlump"], clump_eps_neg=sph["anticlump_epsilon"],
                    clump_eps_pos=sph["anticlump_positive"], clump_n=sph["anticlump_n"],
                    diffusion=sph["density_diffusion"], diffusion_delta=sph["delta"], cfl=tm["cfl"],
                    viscous_factor=tm["viscous_factor"], force_factor=tm["force_factor"],
                    fixed_dt=0.0 if tm["dt"] == "auto" else tm["dt"], resort_every=sph["resort_every"],
                    density_band=tuple(scene["stability"]["density_band"]), tension=sph["tension"],
                    tension_limit=sph["tension_limit"], on_violation=scene["stability"]["on_violation"],
                    exclude_cap=scene["stability"]["exclude_cap"])
    gabs = float(np.linalg.norm(g))
    up = -g / gabs if gabs > 0 else np.eye(dim)[-1]
    xs, rhos, vs, owner = [], [], [], []
    for i, b in enumerate(scene["fluid_blocks"]):
        x = geometry.lattice_points(b["min"], b["max"], dx)
        if b["initial_pressure"] == "hydrostatic" and gabs > 0:
            top = float(np.dot(b["max"], up))
            rho = geometry.hydrostatic_density(top, x @ up, cfg.rho0, cfg.b, cfg.gamma, gabs)
        else:
            rho = np.full(x.shape[0], cfg.rho0)
        v = np.zeros_like(x) + (np.asarray(b["velocity"]) if b["velocity"] is not None else 0.0)
        xs.append(x), rhos.append(rho), vs.append(v), owner.append(np.full(x.shape[0], i, dtype=np.int32))
    walls = []
    for w in scene["walls"]:
        if w["type"] == "tank":
            pts, boxes = geometry.tank(w["min"], w["max"], dx, wall_layers(scene, w), tuple(w["open"]))
        else:
            pts, boxes = geometry.slab(w["min"], w["max"], dx)
        walls.append(WallBlock(w["name"], pts, boxes, motion_params(w["motion"])))
    def joined(parts):                   # one block: no copy
        return parts[0] if len(parts) == 1 else np.concatenate(parts)
    x = joined(xs)
    del xs
    jitter = scene["perturbation"]["jitter"]
    if jitter > 0.0:
        rng = np.random.default_rng(scene["perturbation"]["seed"])
        x = x + rng.uniform(-jitter * dx, jitter * dx, size=x.shape)
    _check_placement(scene, x, joined(owner), walls, cfg)
    return cfg, x, joined(rhos), joined(vs), walls


def _check_placement(scene, x, owner, walls, cfg):
    lo, hi = cfg.domain_lo, cfg.domain_hi
    for k, w in enumerate(walls):
        if w.points.size and (np.any(w.points < lo) or np.any(w.points > hi)):
            raise SceneError(f"scene key 'walls[{k}] ({w.name})': its boundary layers reach "
                             f"{w.points.min(axis=0).tolist()} .. {w.points.max(axis=0).tolist()}, outside the "
                             f"domain {lo.tolist()} .. {hi.tolist()}; enlarge 'domain' by the wall thickness.")
        for blo, bhi in w.boxes:
            inside = np.all((x > blo + 1e-12) & (x < bhi - 1e-12), axis=1)
            if inside.any():
                i = int(np.flatnonzero(inside)[0])
                fb = scene["fluid_blocks"][owner[i]]
                raise SceneError(f"scene key 'fluid_blocks[{owner[i]}] ({fb['name']})' overlaps wall "
                                 f"'walls[{k}] ({w.name})': fluid particle at {np.round(x[i], 6).tolist()} lies in "
                                 f"the wall material {np.round(blo, 6).tolist()} .. {np.round(bhi, 6).tolist()}; "
                                 "fluid must sit on the wetted side of every wall.")
    # overlapping fluid blocks would put two particles at one lattice site (box test: no
    # per-particle scratch memory)
    blocks = scene["fluid_blocks"]
    for a in range(len(blocks)):
        for b in range(a):
            lo_ab = np.maximum(blocks[a]["min"], blocks[b]["min"])
            hi_ab = np.minimum(blocks[a]["max"], blocks[b]["max"])
            if np.all(hi_ab - lo_ab > 0.5 * cfg.dx):
                raise SceneError(f"scene key 'fluid_blocks': blocks overlap: 'fluid_blocks[{a}] ({blocks[a]['name']})' "
                                 f"and 'fluid_blocks[{b}] ({blocks[b]['name']})' share the box "
                                 f"{np.round(lo_ab, 6).tolist()} .. {np.round(hi_ab, 6).tolist()}; "
                                 "make the boxes disjoint.")
