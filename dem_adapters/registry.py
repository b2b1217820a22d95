"""The DEM engines sphdem knows: name -> adapter class, its capabilities, and whether it can run
on this machine (with how to install it when it cannot).

Everything that needs the list of engines reads it here: the scene schema's choices for
`dem.engine`, the capability errors ("engine X lacks bonds; available in: ..."), the adapter
conformance suite and `sphdem check`.  Nothing outside dem_adapters imports an engine module.

A new engine is one module with a `DEMAdapter` subclass plus one `register(...)` call below (or in
a plugin, before the scene is loaded).  The adapter class is imported only when it is asked for,
so an engine whose library is missing still appears in the list, marked unavailable with its
install hint, and a scene naming it fails with that hint instead of an ImportError.
"""
import importlib
from dataclasses import dataclass, field


@dataclass
class Engine:
    """One registry entry.  `adapter` is "module:Class"; `probe()` returns None when the engine
    can run here, else the reason it cannot; `install` says how to get it."""
    name: str
    adapter: str
    summary: str
    install: str = ""
    probe: object = None                 # callable () -> None | str
    _cls: object = field(default=None, repr=False)

    def load(self):
        """The adapter class (imported on first use)."""
        if self._cls is None:
            module, cls = self.adapter.split(":")
            self._cls = getattr(importlib.import_module(module), cls)
        return self._cls

    @property
    def capabilities(self):
        return self.load().capabilities

    def unavailable(self):
        """None if the engine can run on this machine, else why not (with the install hint)."""
        reason = self.probe() if self.probe is not None else None
        if reason is None:
            try:
                self.load()
            except ImportError as exc:
                reason = f"cannot import {self.adapter.split(':')[0]} ({exc})"
        if reason is None:
            return None
        return reason + (f"; install: {self.install}" if self.install else "")


ENGINES = {}


def register(name, adapter, summary, install="", probe=None):
    """Add (or replace) an engine; returns its entry."""
    ENGINES[name] = Engine(name, adapter, summary, install, probe)
    return ENGINES[name]


def unregister(name):
    ENGINES.pop(name, None)


def names():
    """Engine names, in registration order (the schema's choices for dem.engine)."""
    return list(ENGINES)


def get(name):
    """The entry of a registered engine (KeyError if unknown: the schema refuses those first)."""
    return ENGINES[name]


def create(name):
    """A new, uninitialised adapter of engine `name`; an engine that cannot run here raises
    CapabilityError with the reason and the install hint."""
    from dem_adapters.base import CapabilityError
    entry = get(name)
    why = entry.unavailable()
    if why is not None:
        raise CapabilityError(f"scene key 'dem.engine': engine '{name}' is not usable on this machine: {why}.")
    return entry.load()()


def capabilities():
    """name -> Capabilities of every engine that can be imported (for capability errors)."""
    out = {}
    for name, entry in ENGINES.items():
        try:
            out[name] = entry.capabilities
        except ImportError:
            continue
    return out


def report():
    """Lines for `sphdem check --engines`: each engine, usable or not and why, and what it can do."""
    lines = []
    for name, entry in ENGINES.items():
        why = entry.unavailable()
        if why is None:
            caps = entry.capabilities
            can = [k.replace("supports_", "") for k, v in vars(caps).items() if v]
            cannot = [k.replace("supports_", "") for k, v in vars(caps).items() if not v]
            lines.append(f"  {name:10s} usable    {entry.summary}; supports: {', '.join(can)}"
                         + (f"; not: {', '.join(cannot)}" if cannot else ""))
        else:
            lines.append(f"  {name:10s} missing   {entry.summary}; {why}")
    return lines


register("reference", "dem_adapters.reference.adapter:ReferenceAdapter",
         "sphdem's own DEM (numba): discs/spheres, Hooke contacts, breakable parallel bonds")
register("liggghts", "dem_adapters.liggghts.adapter:LiggghtsAdapter",
         "LIGGGHTS 3.8 (library interface, in its own process): spheres, Hooke contacts, walls; no bonds",
         install="apt-get install liggghts libliggghts-dev (Debian 12; make setup does it as root)",
         probe=lambda: __import__("dem_adapters.liggghts.adapter", fromlist=["available"]).available())
register("yade", "dem_adapters.yade.adapter:YadeAdapter",
         "YADE 2023.02a (its Python module, in the sphdem process): spheres, viscoelastic contacts, walls; no bonds yet",
         install="apt-get install yade python3-yade (Debian 12; make setup does it as root)",
         probe=lambda: __import__("dem_adapters.yade.adapter", fromlist=["available"]).available())
