"""HDF5 frames, an XDMF sidecar for ParaView, and checkpoints — the only module importing h5py.

Every file is written to a temporary name in the same folder and renamed into place (atomic on
POSIX), so a run killed mid-write never leaves a corrupt frame or checkpoint: a file either exists
complete or does not exist.  One frame per file keeps frames already written out of reach of any
later write.  Vectors are stored with 3 components (z = 0 in 2D) so ParaView reads them as
vectors; the run's dimension is the `dim` attribute.
"""
import hashlib
import json
import os
import re
import shutil
import subprocess

import h5py
import numpy as np

FRAME_FIELDS = {  # set -> (dataset name, particle array, vector?)
    "fluid": [("velocity", "v", True), ("density", None, False), ("pressure", "p", False),
              ("mass", "m", False), ("voidage", "eps", False)],
    "boundary": [("velocity", "v", True), ("density", "rho", False), ("pressure", "p", False)],
    "dem": [("velocity", "v", True), ("angular_velocity", "omega", True), ("radius", "radius", False),
            ("mass", "mass", False), ("bonds", "bonds", False), ("force", "force", True)],
}
KIND_CODE = {"fluid": 0, "boundary": 1}   # DEM particles: 2 free solid, 3 structure (their own `kind`)
LINE_FIELDS = {"bonds": [("sigma", "sigma"), ("tau", "tau")]}   # per-line (cell) data, Pa


def git_revision():
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        rev = subprocess.run(["git", "-C", here, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "-C", here, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5)
        if rev.returncode == 0:
            return rev.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return "unknown"


class OutputError(RuntimeError):
    """A file of the run could not be written (disk full, read-only, I/O error); every file
    written before it is complete (writes go to a temporary name, then are renamed)."""


MIN_FREE = 1 << 20          # [B] always left free on the output disk
_last_size = {}             # file kind (name without digits) -> bytes of the last one written


def _atomic(path, write):
    """Write through a temporary file renamed into place, so a failed write never leaves a partial
    file under the final name.  Refuses (OutputError) when the disk has less free space than
    twice the last file of the same kind plus MIN_FREE, before writing anything."""
    kind = re.sub(r"\d+", "#", os.path.basename(path))
    need = 2 * _last_size.get(kind, 0) + MIN_FREE
    try:
        free = shutil.disk_usage(os.path.dirname(os.path.abspath(path))).free
    except OSError:
        free = None
    if free is not None and free < need:
        raise OutputError(f"cannot write {path}: {free} bytes free on its disk, about {need} needed")
    tmp = f"{path}.tmp-{os.getpid()}"
    try:
        write(tmp)
        os.replace(tmp, path)
        _last_size[kind] = os.path.getsize(path)
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        try:
            if os.path.exists(tmp):
                os.remove(tmp)
        except OSError:
            pass


def write_text_atomic(path, text):
    def w(tmp):
        with open(tmp, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
    _atomic(path, w)


def file_sizes(paths):
    """{file name: bytes} of the files that exist (a checkpoint records what the run had written)."""
    return {os.path.basename(p): os.path.getsize(p) for p in paths if os.path.exists(p)}


def truncate_to(sizes, paths):
    """Cut each appended file back to the size a checkpoint recorded (rows written after it are
    redone on resume); a file the checkpoint did not know is removed."""
    for p in paths:
        if not os.path.exists(p):
            continue
        n = sizes.get(os.path.basename(p))
        if n is None:
            os.remove(p)
        else:
            with open(p, "r+b") as fh:
                fh.truncate(n)


def _pad3(a):
    if a.ndim == 2 and a.shape[1] < 3:
        return np.hstack([a, np.zeros((a.shape[0], 3 - a.shape[1]))])
    return a


def write_frame(path, sets, t, step, dim, meta, lines=None):
    """One frame: for each particle set its ids, kind, positions and fields; run metadata as attrs.
    lines: {name: object with `pairs` (M, 2) row indices into the set 'dem' and LINE_FIELDS}
    (bonds, drawn by ParaView as line cells)."""
    def w(tmp):
        with h5py.File(tmp, "w") as f:
            f.attrs.update({"time": t, "step": step, "dim": dim, **meta})
            for name, ps in sets.items():
                g = f.create_group(name)
                g.create_dataset("id", data=ps.id)
                kind = getattr(ps, "kind_code", None)   # per-particle kind (DEM sets)
                g.create_dataset("kind", data=np.full(ps.n, KIND_CODE[name], dtype=np.int8) if kind is None
                                 else np.asarray(kind, dtype=np.int8))
                g.create_dataset("x", data=_pad3(ps.x))
                for dname, arr, vec in FRAME_FIELDS[name]:
                    data = ps.rhat / ps.eps if arr is None else getattr(ps, arr)
                    g.create_dataset(dname, data=_pad3(data) if vec else data)
            for name, ln in (lines or {}).items():
                g = f.create_group(name)
                g.create_dataset("pairs", data=np.asarray(ln.pairs, dtype=np.int32).reshape(-1, 2))
                for dname, arr in LINE_FIELDS[name]:
                    g.create_dataset(dname, data=np.asarray(getattr(ln, arr), float))
    _atomic(path, w)


def read_frame(path):
    """{'time', 'step', 'dim', set: {dataset: array}} of a frame file."""
    out = {}
    with h5py.File(path, "r") as f:
        out.update({k: f.attrs[k] for k in ("time", "step", "dim")})
        for name in f:
            out[name] = {k: f[name][k][()] for k in f[name]}
    return out


def write_xdmf(path, frames, counts, line_counts=None):
    """XDMF 3 sidecar: one temporal collection per particle set over the frame files.

    frames: list of (time, frame file path relative to the xdmf); counts: {set: n particles, or a
    list of n per frame};
    line_counts: {line set: [M per frame]} for line cells over the 'dem' points (bonds)."""
    lines = ['<?xml version="1.0" ?>', '<Xdmf Version="3.0">', "  <Domain>"]
    for name, per_frame in (line_counts or {}).items():
        n = counts["dem"]
        lines.append(f'    <Grid Name="{name}" GridType="Collection" CollectionType="Temporal">')
        for (t, rel), m in zip(frames, per_frame):
            if m == 0:            # every bond broken: no line cells in this frame
                continue
            lines += [f'      <Grid Name="{name}" GridType="Uniform">', f'        <Time Value="{t:.9g}"/>',
                      f'        <Topology TopologyType="Polyline" NumberOfElements="{m}" NodesPerElement="2">'
                      f'<DataItem Dimensions="{m} 2" NumberType="Int" Precision="4" Format="HDF">{rel}:/{name}/pairs'
                      '</DataItem></Topology>',
                      f'        <Geometry GeometryType="XYZ"><DataItem Dimensions="{n} 3" NumberType="Float" '
                      f'Precision="8" Format="HDF">{rel}:/dem/x</DataItem></Geometry>']
            for dname, _ in LINE_FIELDS[name]:
                lines.append(f'        <Attribute Name="{dname}" AttributeType="Scalar" Center="Cell"><DataItem '
                             f'Dimensions="{m}" NumberType="Float" Precision="8" Format="HDF">{rel}:/{name}/{dname}'
                             '</DataItem></Attribute>')
            lines.append("      </Grid>")
        lines.append("    </Grid>")
    for name, count in counts.items():
        lines.append(f'    <Grid Name="{name}" GridType="Collection" CollectionType="Temporal">')
        for k, (t, rel) in enumerate(frames):
            n = count[k] if isinstance(count, list) else count     # per frame when particles were excluded
            item = lambda d, dims: (f'<DataItem Dimensions="{dims}" NumberType="{"Int" if d in ("id", "kind") else "Float"}" '
                                    f'Precision="{1 if d == "kind" else 8}" Format="HDF">{rel}:/{name}/{d}</DataItem>')
            lines += [f'      <Grid Name="{name}" GridType="Uniform">', f'        <Time Value="{t:.9g}"/>',
                      f'        <Topology TopologyType="Polyvertex" NumberOfElements="{n}" NodesPerElement="1"/>',
                      f'        <Geometry GeometryType="XYZ">{item("x", f"{n} 3")}</Geometry>',
                      f'        <Attribute Name="id" AttributeType="Scalar" Center="Node">{item("id", n)}</Attribute>',
                      f'        <Attribute Name="kind" AttributeType="Scalar" Center="Node">{item("kind", n)}</Attribute>']
            for dname, _, vec in FRAME_FIELDS[name]:
                lines.append(f'        <Attribute Name="{dname}" AttributeType="{"Vector" if vec else "Scalar"}" '
                             f'Center="Node">{item(dname, f"{n} 3" if vec else n)}</Attribute>')
            lines.append("      </Grid>")
        lines.append("    </Grid>")
    lines += ["  </Domain>", "</Xdmf>", ""]
    write_text_atomic(path, "\n".join(lines))


def write_checkpoint(path, arrays, scalars, scene_yaml, meta):
    """Full restart state: every particle array, the solver/driver scalars, the resolved scene."""
    def w(tmp):
        with h5py.File(tmp, "w") as f:
            f.attrs.update(meta)
            f.attrs["scene"] = scene_yaml
            f.attrs["scene_sha256"] = scene_digest(scene_yaml)
            f.attrs["scalars"] = json.dumps(scalars)
            for key, a in arrays.items():
                f.create_dataset(key, data=a)
    _atomic(path, w)


def scene_digest(scene_yaml):
    """SHA-256 of a checkpoint's stored scene text: an edit of the stored scene shows on resume."""
    return hashlib.sha256(scene_yaml.encode("utf-8")).hexdigest()


def stored_scene_edited(path):
    """True if the checkpoint's stored scene no longer matches the digest written with it (False
    for checkpoints written before the digest existed)."""
    with h5py.File(path, "r") as f:
        if "scene_sha256" not in f.attrs:
            return False
        return str(f.attrs["scene_sha256"]) != scene_digest(str(f.attrs["scene"]))


TEMPORARY = re.compile(r"^(latest|[^/]+\.(h5|csv|json|xdmf|png|yaml))\.tmp-(\d+)$")
RUN_FOLDERS = ("", "frames", "checkpoints", "snapshots")


def remove_stale_temporaries(folder):
    """Remove the temporary files (<name>.tmp-PID, _atomic) that a killed run left in the run
    folder `folder` and its frames/, checkpoints/ and snapshots/: only names of the files a run
    writes (.h5, .csv, .json, .xdmf, .png, .yaml, latest), and only when process PID is not
    alive on this machine.  Returns the paths removed."""
    removed = []
    for sub in RUN_FOLDERS:
        d = os.path.join(folder, sub)
        try:
            names = os.listdir(d)
        except OSError:
            continue
        for name in names:
            m = TEMPORARY.match(name)
            path = os.path.join(d, name)
            if not m or _alive(int(m.group(3))) or not os.path.isfile(path):
                continue
            try:
                os.remove(path)
                removed.append(path)
            except OSError:
                pass
    return removed


def _alive(pid):
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def read_checkpoint(path):
    """(arrays {set/name: array}, scalars dict, scene YAML text)."""
    arrays = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                arrays[name] = obj[()]
        f.visititems(visit)
        return arrays, json.loads(f.attrs["scalars"]), str(f.attrs["scene"])
