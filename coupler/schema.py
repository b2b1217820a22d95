"""The typed scene schema: every key, its type, default, units and meaning, in one place.

A scene YAML only overrides these defaults.  `resolve(raw)` checks types and values and returns
the full scene as nested dicts; every error is a `SceneError` naming the key path, the value and
what is allowed (with the closest valid key for a typo).  `docs/scene_reference.md` is generated
from this module (`sphdem schema`).
"""
import difflib
import math

REQUIRED = object()


class SceneError(ValueError):
    """A scene that cannot run; the message names the key, the value and what is allowed."""


class F:
    """One scene key.  kind: float | int | str | bool | choice | vector | pair | bools | faces."""

    def __init__(self, default, kind, unit="-", doc="", positive=False, nonneg=False, choices=None, auto=False):
        self.default, self.kind, self.unit, self.doc = default, kind, unit, doc
        self.positive, self.nonneg, self.choices, self.auto = positive, nonneg, choices, auto


class Blocks:
    """A list of blocks, each a section (dict of F)."""

    def __init__(self, fields, doc=""):
        self.fields, self.doc = fields, doc


MOTION = {
    "type": F("fixed", "choice", doc="prescribed motion of the block", choices=["fixed", "linear", "sinusoidal"]),
    "velocity": F(None, "vector", "m/s", "linear: constant velocity"),
    "start": F(0.0, "float", "s", "linear/sinusoidal: time the motion starts", nonneg=True),
    "stop": F(math.inf, "float", "s", "linear: time the motion stops"),
    "amplitude": F(None, "vector", "m", "sinusoidal: displacement amplitude"),
    "frequency": F(None, "float", "Hz", "sinusoidal: frequency", positive=True),
}

SCHEMA = {
    "name": F("scene", "str", doc="name of the scene (used for output file names)"),
    "extends": F(None, "str", doc="path of a scene this one overrides (relative to this file)"),
    "dim": F(2, "choice", doc="spatial dimension", choices=[2, 3]),
    "gravity": F(None, "vector", "m/s^2", "gravitational acceleration; default (0, -9.81) in 2D, "
                                         "(0, 0, -9.81) in 3D; a body force for periodic channels"),
    "domain": {
        "min": F(REQUIRED, "vector", "m", "lower corner of the simulation box (must contain every block)"),
        "max": F(REQUIRED, "vector", "m", "upper corner of the simulation box"),
        "periodic": F(None, "bools", doc="periodic axes, e.g. [true, false]; default none"),
    },
    "time": {
        "end": F(REQUIRED, "float", "s", "simulated end time", positive=True),
        "dt": F("auto", "float", "s", "time step; 'auto' = adaptive from the limits below", positive=True, auto=True),
        "cfl": F(0.25, "float", doc="CFL number: dt <= cfl h / (c_s + |v|max)", positive=True),
        "viscous_factor": F(0.125, "float", doc="viscous limit: dt <= factor h^2 / nu", positive=True),
        "force_factor": F(0.25, "float", doc="force limit: dt <= factor sqrt(h / |a|max)", positive=True),
    },
    "fluid": {
        "density": F(1000.0, "float", "kg/m^3", "reference density rho0", positive=True),
        "viscosity": F(1.0e-3, "float", "Pa s", "dynamic viscosity mu", nonneg=True),
        "sound_speed": F("auto", "float", "m/s", "numerical sound speed c_s; 'auto' = "
                         "sound_speed_factor x max_velocity", positive=True, auto=True),
        "max_velocity": F("auto", "float", "m/s", "expected largest flow speed; 'auto' = 2 sqrt(|g| H) "
                          "with H the height of the tallest fluid block (dam-break front speed)",
                          positive=True, auto=True),
        "sound_speed_factor": F(10.0, "float", doc="c_s / max_velocity (>= 10 keeps density "
                                "variations near 1%)", positive=True),
        "gamma": F(7.0, "float", doc="Tait exponent (eq. 46)", positive=True),
    },
    "sph": {
        "dx": F(REQUIRED, "float", "m", "particle spacing", positive=True),
        "h_over_dx": F(1.3, "float", doc="smoothing length / particle spacing", positive=True),
        "kernel": F("wendland_c2", "choice", doc="smoothing kernel (eq. 41)", choices=["wendland_c2", "cubic_spline"]),
        "viscosity": F("morris", "choice", doc="laminar viscosity model (eq. 44)", choices=["morris", "none"]),
        "artificial_viscosity": F(0.0, "float", doc="alpha of Monaghan's artificial viscosity, added to "
                                  "the laminar term when > 0 (not in the paper; stabilises thin jets)", nonneg=True),
        "anticlump": F("monaghan", "choice", doc="anti-clump / tensile-instability term (eq. 45)",
                       choices=["monaghan", "none"]),
        "anticlump_epsilon": F(0.2, "float", doc="eps_R of eq. 45 for negative pressure", nonneg=True),
        "anticlump_positive": F(0.0, "float", doc="factor of eq. 45 for positive pressure "
                                "(Monaghan 2000 uses 0.01)", nonneg=True),
        "anticlump_n": F(4, "int", doc="exponent n of eq. 45", positive=True),
        "density_diffusion": F("none", "choice", doc="delta-SPH density diffusion (option beyond the paper)",
                               choices=["none", "molteni", "fourtakas"]),
        "delta": F(0.1, "float", doc="delta coefficient of the density diffusion", nonneg=True),
        "resort_every": F(50, "int", doc="steps between re-sorts of particle arrays by cell", positive=True),
    },
    "fluid_blocks": Blocks({
        "name": F("fluid", "str", doc="block name (in errors and output)"),
        "min": F(REQUIRED, "vector", "m", "lower corner of the fluid box"),
        "max": F(REQUIRED, "vector", "m", "upper corner of the fluid box"),
        "velocity": F(None, "vector", "m/s", "initial velocity; default at rest"),
        "initial_pressure": F("hydrostatic", "choice", doc="initial pressure: hydrostatic below the "
                              "block top, or zero", choices=["hydrostatic", "zero"]),
    }, doc="boxes filled with fluid particles on a square lattice of spacing sph.dx"),
    "walls": Blocks({
        "name": F("wall", "str", doc="block name"),
        "type": F(REQUIRED, "choice", doc="tank: boundary layers around an inner box (open faces "
                  "allowed); slab: a box filled with boundary particles (gate, plate, obstacle)",
                  choices=["tank", "slab"]),
        "min": F(REQUIRED, "vector", "m", "tank: inner lower corner; slab: lower corner"),
        "max": F(REQUIRED, "vector", "m", "tank: inner upper corner; slab: upper corner"),
        "open": F([], "faces", doc="tank faces without a wall: x-, x+, y-, y+, z-, z+"),
        "layers": F("auto", "int", doc="boundary layers; 'auto' = enough for the kernel support "
                    "ceil(2h/dx)", positive=True, auto=True),
        "motion": MOTION,
    }, doc="fixed or moving boundary particles (no-slip, Adami et al. 2012)"),
    "stability": {
        "density_band": F([0.8, 1.2], "pair", doc="allowed rho/rho0 range; outside it the run stops"),
    },
    "output": {
        "every": F(0.01, "float", "s", "simulated time between frames", positive=True),
        "checkpoint_every": F(0.05, "float", "s", "simulated time between checkpoints", positive=True),
        "front_every": F(0.0, "float", "s", "time between surge-front samples (0 = every 10 steps)", nonneg=True),
        "front_axis": F(0, "int", doc="axis of the surge-front position (max of the fluid coordinate)", nonneg=True),
        "progress": F(True, "bool", doc="print a progress line on long runs"),
    },
    "report": {
        "type": F("none", "choice", doc="plot written after the run", choices=["none", "dam_break_front"]),
        "column_width": F(None, "float", "m", "dam_break_front: initial column width a", positive=True),
    },
}


# ---------------------------------------------------------------------------------- resolving
def _err(path, value, allowed):
    return SceneError(f"scene key '{path}': got {value!r}; {allowed}.")


def _suggest(key, valid):
    close = difflib.get_close_matches(str(key), list(valid), n=1, cutoff=0.5)
    return f" Did you mean '{close[0]}'?" if close else ""


def _number(path, v, spec, integer=False):
    if isinstance(v, str):
        # PyYAML (YAML 1.1) reads 1e-3 (no dot) as a string: accept what float() accepts
        try:
            v = float(v)
        except ValueError:
            pass
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _err(path, v, f"expected {'an integer' if integer else 'a number'}"
                            f"{' or auto' if spec.auto else ''} [{spec.unit}]")
    if integer and not float(v).is_integer():
        raise _err(path, v, "expected an integer")
    if not math.isfinite(v) and not (v == math.inf and path.endswith("stop")):
        raise _err(path, v, "expected a finite number")
    if spec.positive and v <= 0:
        raise _err(path, v, f"must be > 0 [{spec.unit}]")
    if spec.nonneg and v < 0:
        raise _err(path, v, f"must be >= 0 [{spec.unit}]")
    return int(v) if integer else float(v)


def _value(path, v, spec, dim):
    if v is None:
        return None
    if spec.auto and v == "auto":
        return "auto"
    k = spec.kind
    if k == "float":
        return _number(path, v, spec)
    if k == "int":
        return _number(path, v, spec, integer=True)
    if k == "str":
        if not isinstance(v, str):
            raise _err(path, v, "expected a string")
        return v
    if k == "bool":
        if not isinstance(v, bool):
            raise _err(path, v, "expected true or false")
        return v
    if k == "choice":
        if v not in spec.choices:
            raise _err(path, v, f"allowed: {', '.join(map(str, spec.choices))}")
        return v
    if k in ("vector", "pair", "bools"):
        n = 2 if k == "pair" else dim
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise _err(path, v, f"expected a list of {n} {'booleans' if k == 'bools' else 'numbers'}")
        if k == "bools":
            if not all(isinstance(e, bool) for e in v):
                raise _err(path, v, "expected booleans")
            return list(v)
        return [_number(f"{path}[{i}]", e, F(0, "float", spec.unit)) for i, e in enumerate(v)]
    if k == "faces":
        names = [f"{a}{s}" for a in "xyz"[:dim] for s in "-+"]
        if not isinstance(v, (list, tuple)) or any(e not in names for e in v):
            raise _err(path, v, f"expected a list of faces from {names}")
        return list(v)
    raise AssertionError(k)


def _section(path, raw, fields, dim):
    raw = {} if raw is None else raw
    if not isinstance(raw, dict):
        raise _err(path, raw, "expected a mapping of keys")
    for key in raw:
        if key not in fields:
            raise SceneError(f"scene key '{path}{key}' is unknown.{_suggest(key, fields)} "
                             f"Valid keys here: {', '.join(fields)}.")
    out = {}
    for key, spec in fields.items():
        p = f"{path}{key}"
        if isinstance(spec, dict):
            out[key] = _section(p + ".", raw.get(key), spec, dim)
        elif isinstance(spec, Blocks):
            items = raw.get(key, [])
            if not isinstance(items, list):
                raise _err(p, items, "expected a list of blocks")
            out[key] = [_section(f"{p}[{i}].", it, spec.fields, dim) for i, it in enumerate(items)]
        else:
            if key in raw:
                out[key] = _value(p, raw[key], spec, dim)
            elif spec.default is REQUIRED:
                raise SceneError(f"scene key '{p}' is required: {spec.doc} [{spec.unit}].")
            else:
                out[key] = spec.default
    return out


def resolve(raw):
    """Check a raw scene mapping (after `extends:`) against SCHEMA; return the full scene."""
    if raw is not None and not isinstance(raw, dict):
        raise SceneError(f"the scene's top level must be a mapping of keys; got {type(raw).__name__}.")
    if not raw:
        raise SceneError("the scene is empty: it needs at least domain, time, sph and one fluid "
                         "block or wall (see docs/scene_reference.md).")
    dim = raw.get("dim", 2)
    if dim not in (2, 3):
        raise _err("dim", dim, "allowed: 2, 3")
    return _section("", raw, SCHEMA, dim)


# ---------------------------------------------------------------------------------- reference
def reference_markdown():
    """The scene reference (docs/scene_reference.md), generated from SCHEMA."""
    lines = ["# Scene reference", "",
             "Generated from `coupler/schema.py` by `sphdem schema`; do not edit by hand.", "",
             "A scene is a YAML file whose keys override these defaults. Unknown keys are errors.", ""]

    def emit(prefix, fields):
        rows = []
        for key, spec in fields.items():
            if isinstance(spec, dict):
                emit(f"{prefix}{key}.", spec)
            elif isinstance(spec, Blocks):
                lines.extend([f"## `{prefix}{key}` (list)", "", spec.doc, ""])
                emit(f"{prefix}{key}[].", spec.fields)
            else:
                d = "required" if spec.default is REQUIRED else repr(spec.default)
                ch = f" One of: {', '.join(map(str, spec.choices))}." if spec.choices else ""
                rows.append(f"| `{prefix}{key}` | {spec.kind} | {spec.unit} | {d} | {spec.doc}.{ch} |")
        if rows:
            lines.extend([f"### `{prefix.rstrip('.') or 'top level'}`", "",
                          "| key | type | units | default | meaning |", "|---|---|---|---|---|", *rows, ""])

    emit("", SCHEMA)
    return "\n".join(lines)
