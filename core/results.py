"""HDF5 result files: written chunk by chunk during a run, read back without rattle too.

A netCDF4 / CF-1.8 file that stays plain HDF5: every dataset carries ``units`` (UDUNITS
spelling) and ``long_name`` attributes, ``time`` is a dimension scale (the netCDF dimension
and coordinate) that every signal and state is attached to, each pair's impact times are the
dimension of its flank and velocity, and no attribute is a boolean (netCDF has none).
``xarray.open_dataset(path, group="signals/mesh1")`` opens one block's signals; the whole
file as one Dataset: ``rattle.load(path).to_xarray()``. Layout::

    /                       attrs: format, Conventions, title, source, rattle_version,
                                   numpy_version, numba_version, h5py_version, created,
                                   model_name, complete (0/1), status, t_start, t_end (the
                                   effective ones: --t-end included), samples_written
    /time                   (n,) s
    /signals/BLOCK/OUTPUT   (n,) recorded outputs; attrs also max / min over solver steps
    /states/NAME/STATE      (n,) the state vector (DOF positions and speeds, internal states,
                                 energy ledger)
    /events/PAIR/time       (m,) s, one row per contact of a clearance element (backlash
                                 pair): the time of entry
    /events/PAIR/velocity   (m,) m/s (rad/s for a backlash block), Xdot at the entry (NaN:
                                 the contact was closed at the start)
    /events/PAIR/exit_time, exit_velocity   the same at the exit (NaN: closed at the end)
    /events/PAIR/peak_force (m,) N (N m for a backlash block), peak |F| of the contact
    /events/PAIR/flank      (m,) +1 drive flank, -1 coast flank
                            attrs: entries_drive, entries_coast, impacts_drive,
                                   impacts_coast (the entries with 1/2 m_eq Xdot^2 >=
                                   impact_energy_threshold, J), time_contact_drive,
                                   time_contact_coast (s), m_eq (equivalent mass of the
                                   pair, 1 / (R_a^2 / J_a + R_b^2 / J_b), kg; kg m^2 for
                                   a backlash block)
    /solver                 attrs: settings and statistics (steps, rejected, rhs_evaluations,
                                   events, wall_time, compile_time, cache)
    /model/yaml             the model file's text; attrs: overrides, plugins, plugin_files,
                                   plugin_sha1 (the plugins' source files and their hashes)
    /model/parameters/BLOCK/PARAM   resolved parameter values in SI, attrs units, long_name;
                                   text and choice parameters as attributes of BLOCK

The file is created with ``complete = 0`` and marked complete (1) only at the end of a run.
While it runs, the root attribute ``samples_written`` and each event group's ``written`` say
how much is safely on disk: each is set after its chunk has been flushed.
A run killed at any moment (``kill -9``, a power cut) leaves a ``.part`` whose samples up to
``samples_written`` read back; :func:`load_results` reads an incomplete file that far.

A full disk (or the file-size limit, ``ulimit -f``) is met before it is hit: before each
chunk the writer checks that the file system and the limit leave room for it and for closing
the file, and otherwise stops the run (``DiskFull``) with the file intact.
"""
from dataclasses import dataclass, field
import datetime as _dt
import os
import queue
import threading
import time

import numpy as np

from .chunkio import fits, write_chunks
from .impacts import COLUMNS

FORMAT = "rattle-result/3"


def udunits(unit):
    """A unit in the UDUNITS spelling CF asks for: ``N*m*s/rad`` -> ``N m s/rad``,
    ``kg*m^2`` -> ``kg m^2``; dimensionless is ``1``."""
    return (unit or "1").replace("*", " ")

#: HDF5 filters per compression choice. gzip level 1 with byte shuffling is the default: as
#: small as level 4 (within 1 %), faster to write than lzf, and every HDF5 reader (MATLAB,
#: netCDF, h5py) has its filter; lzf is h5py's own (see benchmarks/README.md).
COMPRESSION = {
    "gzip": dict(compression="gzip", compression_opts=1, shuffle=True),
    "lzf": dict(compression="lzf", shuffle=True),
    "none": {},
}
DEFAULT_COMPRESSION = "gzip"


#: room kept for closing the file (attributes, metadata) when the disk fills up, bytes
CLOSE_RESERVE = 256 * 1024


class DiskFull(OSError):
    """The next chunk would not fit on the disk or under the file-size limit."""


#: writers whose file HDF5 failed to write: kept alive to the end of the process, because
#: releasing the objects of such a file crashes the HDF5 library (a segfault in h5py's
#: deallocation, seen after "File too large")
_BROKEN = []


#: room needed for a result file's header (datasets, attributes) besides the model's text
HEADER_RESERVE = 256 * 1024


def _room(folder, path):
    """Bytes a file (``path`` in ``folder``; None: a new one) may still grow by: the file
    system's free space and the process's file-size limit (``ulimit -f``), the smaller."""
    import resource

    st = os.statvfs(folder or ".")
    room = st.f_bavail * st.f_frsize
    soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    if soft != resource.RLIM_INFINITY:
        room = min(room, soft - (os.path.getsize(path) if path else 0))
    return room


#: events per HDF5 chunk of an event dataset (impacts come by the hundred per second)
EVENT_BLOCK = 256


class _Pending:
    """Rows for datasets of one length, kept until they fill whole HDF5 chunks."""

    def __init__(self, block, datasets, direct=False):
        self.block = block
        self.datasets = datasets
        self.direct = direct  # compress the chunks here (chunkio)
        self.parts = []  # lists of columns, one per add
        self.n = 0

    def add(self, columns):
        if len(columns[0]):
            self.parts.append([np.asarray(c) for c in columns])
            self.n += len(columns[0])

    def ready(self, final=False):
        """Rows the next store writes: whole chunks, or everything when final."""
        return self.n if final else self.n - self.n % self.block

    def store(self, final=False):
        k = self.ready(final)
        if k == 0:
            return
        cols = [np.concatenate(c) for c in zip(*self.parts)]
        for ds, col in zip(self.datasets, cols):
            n0 = ds.shape[0]
            ds.resize((n0 + k,))
            if self.direct and n0 % self.block == 0:
                write_chunks(ds, n0, col[:k], self.block)
            else:
                ds[n0:] = col[:k]
        rest = [c[k:] for c in cols]
        self.parts = [rest] if len(rest[0]) else []
        self.n -= k


def _version(lib):
    from importlib import metadata

    try:
        return metadata.version(lib)
    except metadata.PackageNotFoundError:  # pragma: no cover
        return "?"


def _split(name):
    head, _, tail = name.partition(".")
    return head, tail or "value"


class ResultWriter:
    """Writes a result file chunk by chunk; :meth:`submit` hands a chunk to a writer thread.

    The integration loop runs without the GIL, so while it computes the next chunk the
    thread stores (and compresses) the previous one: writing is off the solve path. The
    queue is bounded, so a slow disk holds the solver back instead of filling the memory.
    """

    def __init__(self, path, model, layout, recorded, version, chunk, compression=None,
                 scenario=None):
        import h5py

        self.path = path
        self._last_seq = -1
        self.write_time = 0.0
        self.error = None
        self._queue = None
        self._thread = None
        # HDF5 keeps up to 1 MB of chunks per dataset by default, and partly written chunks
        # of extensible datasets were seen to pile up far beyond it (the RSS grew with the
        # run's length): a cache of four chunks per dataset keeps the memory flat
        folder = os.path.dirname(os.path.abspath(path))
        header = HEADER_RESERVE + 2 * len(model.text.encode())  # the model's text is in it
        if _room(folder, None) < header + CLOSE_RESERVE:  # before HDF5 sees a byte
            raise DiskFull(f"no room for the file's header ({_room(folder, None) / 1e6:.2f} "
                           f"MB left on the disk or under the file-size limit)")
        self.f = h5py.File(path, "w", rdcc_nbytes=4 * 8 * max(16, chunk), rdcc_w0=1.0)
        # the header (about 0.2 s of HDF5 calls for the reference model) is written by the
        # writer thread while the solver runs, or at the first chunk without a thread
        self._header = (model, layout, recorded, version, chunk, compression, scenario)

    def _ensure_header(self):
        """Write the header if it is not written yet; a failure is the writer's error (HDF5
        failed on the header: its state is unreliable, see _BROKEN)."""
        if self._header is None:
            return
        args, self._header = self._header, None
        try:
            self._create(*args)
        except Exception as exc:
            self.error = exc
            _BROKEN.append(self)

    def _create(self, model, layout, recorded, version, chunk, compression, scenario):
        """The header: attributes, every dataset (empty), the model's text and values."""
        f = self.f
        self.samples_written = 0
        f.attrs["format"] = FORMAT
        f.attrs["rattle_version"] = version
        f.attrs["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        f.attrs["model_name"] = model.name
        f.attrs["Conventions"] = "CF-1.8"
        f.attrs["title"] = f"rattle run of model {model.name}"
        f.attrs["source"] = f"rattle {version}"
        f.attrs["complete"] = np.int8(0)  # 0/1, not a boolean: netCDF has no boolean type
        f.attrs["status"] = "running"
        for lib in ("numpy", "numba", "h5py"):
            f.attrs[f"{lib}_version"] = _version(lib)
        scenario = scenario or model.scenario  # the effective one (--t-end)
        f.attrs["t_start"] = scenario["t_start"]
        f.attrs["t_end"] = scenario["t_end"]
        self.block = max(16, chunk)  # samples per HDF5 chunk: written only whole
        opts = dict(maxshape=(None,), chunks=(self.block,),
                    **COMPRESSION[compression or DEFAULT_COMPRESSION])
        ev_opts = dict(opts, chunks=(EVENT_BLOCK,))
        f.attrs["samples_written"] = np.int64(0)
        self.time = f.create_dataset("time", shape=(0,), dtype="f8", **opts)
        self.time.make_scale("time")  # the netCDF dimension and coordinate of every sample
        self.time.attrs["axis"] = "T"
        self.time.attrs["standard_name"] = "time"
        self.time.attrs["units"] = udunits("s")
        self.time.attrs["long_name"] = "time axis of the samples"
        self.sig = []
        for s in recorded:
            g, n = _split(s.name)
            ds = f.require_group("signals").require_group(g).create_dataset(
                n, shape=(0,), dtype="f8", **opts)
            ds.attrs["units"] = udunits(s.unit)
            ds.attrs["long_name"] = s.description
            ds.dims[0].attach_scale(self.time)
            self.sig.append(ds)
        self.states = []
        for name, unit in zip(layout.state_names, layout.state_units):
            g, n = _split(name)
            ds = f.require_group("states").require_group(g).create_dataset(
                n, shape=(0,), dtype="f8", **opts)
            ds.attrs["units"] = udunits(unit)
            ds.attrs["long_name"] = f"state {name}"
            ds.dims[0].attach_scale(self.time)
            self.states.append(ds)
        self.events = []
        ev = f.require_group("events")
        for i in layout.clearances:
            kb = layout.kernels[i]
            g = ev.require_group(kb.name)
            g.attrs["long_name"] = (f"contacts of clearance element {kb.name} "
                                    f"({kb.spec.cls.name}), one row per contact")
            xdot = udunits(f"{kb.spec.cls.clearance_unit}/s")
            force = next(iter(kb.spec.cls.outputs), None)
            dsets = []
            spec = {
                "time": ("f8", "s", "time of entry into contact (the run's start for a "
                         "contact closed then)"),
                "velocity": ("f8", xdot, "Xdot at the entry (signed; NaN: closed at the "
                             "start)"),
                "exit_time": ("f8", "s", "time of exit from contact (NaN: still closed at "
                              "the end)"),
                "exit_velocity": ("f8", xdot, "Xdot at the exit (signed)"),
                "peak_force": ("f8", udunits(force.unit) if force else "1",
                               f"peak |{force.name if force else 'force'}| of the contact"),
                "flank": ("i1", "1", "+1 drive flank (X = +b/2), -1 coast flank (X = -b/2)"),
            }
            for name in COLUMNS:  # the order of the loop's record columns
                dtype, unit, long_name = spec[name]
                ds = g.create_dataset(name, shape=(0,), dtype=dtype, **ev_opts)
                ds.attrs["units"] = udunits(unit)
                ds.attrs["long_name"] = long_name
                dsets.append(ds)
            dsets[0].make_scale("time")  # each pair's contacts on a dimension of their own
            for ds in dsets[1:]:
                ds.dims[0].attach_scale(dsets[0])
            self.events.append((g, dsets))
        for g, _ in self.events:
            g.attrs["written"] = np.int64(0)
        # every sample dataset is float64 with the same creation options: one check serves
        self._samples = _Pending(self.block, [self.time, *self.sig, *self.states],
                                 direct=fits(self.time, self.block))
        self._ev = [_Pending(EVENT_BLOCK, dsets) for _, dsets in self.events]
        mg = f.require_group("model")
        mg.create_dataset("yaml", data=model.text)
        mg["yaml"].attrs["long_name"] = "text of the model file as run"
        mg.attrs["overrides"] = list(model.overrides)
        # what else shaped the run: the plugins' code, by file and hash
        mg.attrs["plugins"] = [p[0] for p in model.plugins]
        mg.attrs["plugin_files"] = [p[1] for p in model.plugins]
        mg.attrs["plugin_sha1"] = [p[2] for p in model.plugins]
        pg = mg.require_group("parameters")
        for name, spec in model.blocks.items():
            bg = pg.require_group(name)
            bg.attrs["type"] = spec.cls.name
            for prm in spec.cls.params:
                v = spec.values.get(prm.name)
                if v is None:
                    continue
                if isinstance(v, str):
                    bg.attrs[prm.name] = v
                    continue
                try:
                    arr = np.asarray(v, dtype=float)
                except (TypeError, ValueError):
                    bg.attrs[prm.name] = repr(v)
                    continue
                ds = bg.create_dataset(prm.name, data=arr)
                ds.attrs["units"] = udunits(prm.unit)
                ds.attrs["long_name"] = prm.doc
        f.flush()

    # ---- the writer thread -----------------------------------------------------------
    def start(self, depth=4):
        """Start the writer thread; at most ``depth`` chunks wait in its queue."""
        self._queue = queue.Queue(maxsize=depth)
        self._thread = threading.Thread(target=self._work, name="rattle-writer", daemon=True)
        self._thread.start()

    def _work(self):
        t0 = time.perf_counter()
        self._ensure_header()
        self.write_time += time.perf_counter() - t0
        while True:
            item = self._queue.get()
            if item is None:
                return
            if self.error is not None:
                continue  # drain: the main thread reports the first error
            t0 = time.perf_counter()
            try:
                self.write_chunk(*item)
            except BaseException as exc:  # e.g. disk full: reported by the main thread
                self.error = exc
            self.write_time += time.perf_counter() - t0

    def submit(self, samples, events, seq=None):
        """Queue one chunk: ``samples`` = (t, states, signals), ``events`` = (t, pair, flank,
        velocity); the arrays must not be reused by the caller (pass copies). ``seq``: the
        chunk's number; a number already taken is ignored (a Ctrl-C may make the caller
        hand the same chunk again)."""
        if seq is not None and seq <= self._last_seq:
            return
        if self._thread is None:
            t0 = time.perf_counter()
            self._ensure_header()
            if self.error is None:
                self.write_chunk(samples, events)
            self.write_time += time.perf_counter() - t0
        elif self.error is None:  # else the main thread reports it and stops the run
            self._queue.put((samples, events))  # a Ctrl-C in a blocked put: not yet taken
        if seq is not None:
            self._last_seq = seq

    def drain(self):
        """Wait until every queued chunk is written; return the writer's error, or None."""
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None
        return self.error

    def _check_room(self, n_samples, n_events):
        """Raise DiskFull unless the samples and events (bounded by their uncompressed size)
        and the closing of the file fit."""
        need = (8 * n_samples * (1 + len(self.sig) + len(self.states)) + 41 * n_events
                + CLOSE_RESERVE)
        room = _room(os.path.dirname(os.path.abspath(self.path)), self.path)
        if room < need:
            n = self.time.shape[0]
            held = (f"the file holds the samples up to t = {self.time[n - 1]:.6g} s" if n
                    else "the file holds no sample yet")
            raise DiskFull(f"no room for the next chunk ({need / 1e6:.2f} MB needed, "
                           f"{max(room, 0) / 1e6:.2f} MB left); {held}")

    def write_chunk(self, samples, events, final=False):
        """Take one chunk of the run; store what fills whole HDF5 chunks, flush, then record
        it as written (see the module doc). ``final``: store the rest too (the run ends).

        Writing whole chunks only means no chunk is ever rewritten: HDF5 moves a chunk that
        grows and reuses its old place, so a crash between the move and the next flush would
        leave the flushed index pointing at overwritten data."""
        t, states, sigs = samples
        self._samples.add([t, *sigs.T, *states.T])
        rows, pair = events
        for c, pend in enumerate(self._ev):
            m = pair == c
            if m.any():
                pend.add([rows[m, j] for j in range(len(COLUMNS))])
        n_ev = sum(p.ready(final) for p in self._ev)
        n = self._samples.ready(final)
        if n == 0 and n_ev == 0:
            return
        self._check_room(n, n_ev)
        self._samples.store(final)
        for pend in self._ev:
            pend.store(final)
        self.f.flush()
        # modify: rewritten in place, never deleted and created again (a crash between the
        # two would lose the watermark)
        self.f.attrs.modify("samples_written", self.time.shape[0])
        for g, dsets in self.events:
            g.attrs.modify("written", dsets[0].shape[0])
        if not final:  # the last chunk: the file is closed (and flushed) right after
            self.f.flush()

    def finish(self, status, solver_attrs, peaks, contact_counts, complete):
        """Store the last samples and the run's attributes, and close the file. Raises
        DiskFull (after closing) if the last samples did not fit."""
        self.drain()
        self._ensure_header()
        tail_error = None
        if self.error is None:
            try:  # the tail that did not fill a whole chunk
                self.write_chunk((np.zeros(0), np.zeros((0, len(self.states))),
                                  np.zeros((0, len(self.sig)))),
                                 (np.zeros((0, len(COLUMNS))),
                                  np.zeros(0, dtype=np.int64)), final=True)
            except DiskFull as exc:
                tail_error = exc
                complete = False
                status = f"failed: {exc}"
            except Exception as exc:  # HDF5 itself failed: touch the file no more
                self.error = exc
                raise
        f = self.f
        sg = f.require_group("solver")
        for k, v in solver_attrs.items():
            sg.attrs[k] = v if v is not None else "none"
        for ds, (mx, mn) in zip(self.sig, peaks):
            if mx is not None:
                ds.attrs["max"] = mx
                ds.attrs["min"] = mn
        for (g, _), counts in zip(self.events, contact_counts):
            for k, v in counts.items():
                g.attrs[k] = v
        f.attrs["status"] = status
        f.attrs["complete"] = np.int8(bool(complete))
        f.close()
        if tail_error is not None:
            raise tail_error

    @property
    def broken(self):
        """HDF5 itself failed to write (not a DiskFull found beforehand): the library's state
        is unreliable, and the process should end soon (see ``_BROKEN``)."""
        return self.error is not None and not isinstance(self.error, DiskFull)

    def close(self):
        """Stop the thread and close the file (idempotent; after a failure too)."""
        try:
            self.drain()
        finally:
            if self.broken:
                _BROKEN.append(self)  # never released, never closed: see _BROKEN
            else:
                try:
                    self.f.close()
                except Exception:  # a file the disk left unwritable: nothing to save
                    pass


@dataclass
class Results:
    """A result file read into numpy arrays."""

    path: str
    attrs: dict
    time: np.ndarray
    signals: dict
    units: dict
    states: dict
    events: dict
    solver: dict
    model_yaml: str
    parameters: dict = field(default_factory=dict)
    long_names: dict = field(default_factory=dict)
    peaks: dict = field(default_factory=dict)  # signal -> (max, min) over the solver's steps

    def __getitem__(self, name):
        if name in self.signals:
            return self.signals[name]
        return self.states[name]

    def to_xarray(self, states=False):
        """One ``xarray.Dataset``: every signal (and, with ``states=True``, every state) as
        a variable named ``BLOCK.OUTPUT`` on the ``time`` coordinate, with ``units`` and
        ``long_name``; each pair's contact records as ``PAIR.contact_time`` (entry),
        ``PAIR.flank``, ``PAIR.velocity``, ``PAIR.exit_time``, ``PAIR.exit_velocity``,
        ``PAIR.peak_force`` on a dimension ``PAIR.contact``; the file's attributes. Needs
        xarray (``pip install xarray``)."""
        try:
            import xarray as xr
        except ImportError:  # pragma: no cover
            raise ImportError("to_xarray needs xarray: pip install xarray") from None
        data = {}
        series = {**self.signals, **(self.states if states else {})}
        for name, values in series.items():
            data[name] = ("time", values, {"units": udunits(self.units.get(name, "")),
                                           "long_name": self.long_names.get(name, name)})
        for pair, ev in self.events.items():
            dim = f"{pair}.contact"
            data[f"{pair}.contact_time"] = (dim, ev["time"], {"units": "s"})
            xdot = {"units": ev.get("velocity_units", "m/s")}
            for key, attrs in (("flank", {"units": "1"}), ("velocity", xdot),
                               ("exit_time", {"units": "s"}), ("exit_velocity", xdot),
                               ("peak_force", {"units": ev.get("peak_force_units", "")})):
                if key in ev:
                    data[f"{pair}.{key}"] = (dim, ev[key], attrs)
        attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in self.attrs.items()}
        return xr.Dataset(data, coords={"time": ("time", self.time,
                                                 {"units": "s", "standard_name": "time"})},
                          attrs=attrs)

    def to_dataframe(self, states=False):
        """A ``pandas.DataFrame`` of the signals (and states) indexed by time (s); the units
        are in ``df.attrs["units"]``. Needs pandas."""
        import pandas as pd

        series = {**self.signals, **(self.states if states else {})}
        df = pd.DataFrame(series, index=pd.Index(self.time, name="time"))
        df.attrs["units"] = {n: self.units.get(n, "") for n in series}
        return df


def _units_of(ds):
    """The unit of a dataset: ``units`` (format 2), ``unit`` (format 1)."""
    u = ds.attrs.get("units", ds.attrs.get("unit", ""))
    return u.decode() if isinstance(u, bytes) else str(u)


def load_results(path):
    """Read a result file (or the ``.part`` of an unfinished run) into numpy arrays.

    Returns :class:`Results`: ``time`` (s), ``signals`` and ``states`` (name -> array),
    ``units``, ``events`` (pair -> time, flank, velocity and counts), ``solver``, ``attrs``,
    ``parameters``, ``model_yaml``; ``.to_xarray()`` and ``.to_dataframe()`` convert it.
    An incomplete file is read as far as it was safely flushed (``samples_written``)."""
    import h5py

    def walk(group):
        out = {}
        for g in group:
            for n in group[g]:
                out[f"{g}.{n}"] = group[g][n]
        return out

    with h5py.File(path, "r") as f:
        attrs = dict(f.attrs)
        # an incomplete file (a .part) is read as far as it was flushed
        n = None if attrs.get("complete", True) else (
            attrs.get("samples_written", 0) if "Conventions" in attrs  # format 2
            else attrs.get("samples_written"))
        sig = walk(f["signals"]) if "signals" in f else {}
        sts = walk(f["states"]) if "states" in f else {}
        units = {k: _units_of(v) for k, v in {**sts, **sig}.items()}
        long_names = {k: str(v.attrs.get("long_name", v.attrs.get("description", k)))
                      for k, v in {**sts, **sig}.items()}
        signals = {k: v[:n] for k, v in sig.items()}
        peaks = {k: (float(v.attrs["max"]), float(v.attrs["min"])) for k, v in sig.items()
                 if "max" in v.attrs and "min" in v.attrs}
        states = {k: v[:n] for k, v in sts.items()}
        events = {}
        for name, g in f.get("events", {}).items():
            m = None if n is None else g.attrs.get("written")
            events[name] = {k: g[k][:m] for k in g}
            for key in ("velocity", "peak_force"):
                if key in g:
                    events[name][f"{key}_units"] = _units_of(g[key])
            events[name].update({k: g.attrs[k] for k in g.attrs
                                  if k not in ("description", "long_name", "written")})
        solver = dict(f["solver"].attrs) if "solver" in f else {}
        params = {}
        for name, g in f["model/parameters"].items():
            params[name] = {k: g[k][()] for k in g}
            params[name].update({k: g.attrs[k] for k in g.attrs})
        return Results(path=str(path), attrs=attrs, time=f["time"][:n], signals=signals,
                       units=units, states=states, events=events, solver=solver,
                       model_yaml=f["model/yaml"][()].decode()
                       if isinstance(f["model/yaml"][()], bytes) else f["model/yaml"][()],
                       parameters=params, long_names=long_names, peaks=peaks)
