"""ctypes binding to LIGGGHTS 3.8's C library interface (`libliggghts.so.3`, Debian package
`libliggghts3`): open an instance, run commands, and view its per-atom arrays as numpy arrays.

LIGGGHTS calls exit() on an input error, so this module is only ever loaded in the engine's own
process (dem_adapters/liggghts/server.py); the adapter talks to that process.
"""
import ctypes
import ctypes.util
import os

import numpy as np

LIBRARY = "libliggghts.so.3"
SEARCH = ("/usr/lib/x86_64-linux-gnu", "/usr/lib", "/usr/local/lib")

# per-atom arrays: name -> (ctypes element type, columns; 0 = a vector)
ATOM_ARRAYS = {"id": (ctypes.c_int, 0), "type": (ctypes.c_int, 0), "radius": (ctypes.c_double, 0),
               "rmass": (ctypes.c_double, 0), "density": (ctypes.c_double, 0),
               "x": (ctypes.c_double, 3), "v": (ctypes.c_double, 3), "f": (ctypes.c_double, 3),
               "omega": (ctypes.c_double, 3), "torque": (ctypes.c_double, 3)}


def find_library():
    """Path of libliggghts.so.3, or None when LIGGGHTS is not installed."""
    for d in SEARCH:
        p = os.path.join(d, LIBRARY)
        if os.path.exists(p):
            return p
    name = ctypes.util.find_library("liggghts")
    return name


class Liggghts:
    """One LIGGGHTS instance; `args` are its command-line arguments.  comm: an mpi4py
    communicator whose ranks run it (`lammps_open` on a duplicate of comm; every rank of comm
    calls this), None: `lammps_open_no_mpi` (one process)."""

    def __init__(self, args=(), comm=None):
        path = find_library()
        if path is None:
            raise OSError(f"{LIBRARY} not found (Debian: apt-get install liggghts libliggghts-dev)")
        lib = ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
        lib.lammps_open_no_mpi.argtypes = [ctypes.c_int, ctypes.POINTER(ctypes.c_char_p), ctypes.POINTER(ctypes.c_void_p)]
        lib.lammps_command.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
        lib.lammps_command.restype = ctypes.c_char_p
        lib.lammps_extract_atom.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
        lib.lammps_extract_atom.restype = ctypes.c_void_p
        lib.lammps_extract_global.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
        lib.lammps_extract_global.restype = ctypes.c_void_p
        lib.lammps_get_natoms.argtypes = [ctypes.c_void_p]
        lib.lammps_get_natoms.restype = ctypes.c_int
        lib.lammps_close.argtypes = [ctypes.c_void_p]
        self.lib = lib
        argv = [b"liggghts"] + [a.encode() for a in args]
        c_argv = (ctypes.c_char_p * len(argv))(*argv)
        self.handle = ctypes.c_void_p()
        if comm is None:
            lib.lammps_open_no_mpi(len(argv), c_argv, ctypes.byref(self.handle))
        else:
            from mpi4py import MPI
            # LIGGGHTS uses the communicator it is given as its world without duplicating it: give
            # it a duplicate of its own, apart from the caller's messages on comm
            self.comm = comm.Dup()
            # OpenMPI's MPI_Comm is a pointer: the handle's value is what lammps_open takes
            lib.lammps_open.argtypes = [ctypes.c_int, ctypes.POINTER(ctypes.c_char_p), ctypes.c_void_p,
                                        ctypes.POINTER(ctypes.c_void_p)]
            lib.lammps_open(len(argv), c_argv, ctypes.c_void_p(MPI._handleof(self.comm)), ctypes.byref(self.handle))

    def command(self, cmd):
        """Run one input command (LIGGGHTS exits the process if it is wrong)."""
        self.lib.lammps_command(self.handle, cmd.encode())

    def nlocal(self):
        """Atoms owned by this process."""
        p = self.lib.lammps_extract_global(self.handle, b"nlocal")
        return ctypes.cast(p, ctypes.POINTER(ctypes.c_int))[0] if p else 0

    def natoms(self):
        return self.lib.lammps_get_natoms(self.handle)

    def array(self, name):
        """A numpy view (no copy) of per-atom array `name` over the local atoms, (n,) or (n, 3).
        Views are valid until LIGGGHTS reallocates (atoms added); take them afresh after a run."""
        ctype, cols = ATOM_ARRAYS[name]
        n = self.nlocal()
        ptr = self.lib.lammps_extract_atom(self.handle, name.encode())
        if not ptr or n == 0:
            return np.zeros((0, cols) if cols else 0, dtype=np.float64 if ctype is ctypes.c_double else np.int32)
        if cols:
            rows = ctypes.cast(ptr, ctypes.POINTER(ctypes.POINTER(ctype)))
            base = ctypes.cast(rows[0], ctypes.POINTER(ctype))        # LAMMPS 2D arrays are one block
            return np.ctypeslib.as_array(base, shape=(n, cols))
        return np.ctypeslib.as_array(ctypes.cast(ptr, ctypes.POINTER(ctype)), shape=(n,))

    def close(self):
        if self.handle:
            self.lib.lammps_close(self.handle)
            self.handle = ctypes.c_void_p()
        if getattr(self, "comm", None) is not None:
            self.comm.Free()
            self.comm = None
