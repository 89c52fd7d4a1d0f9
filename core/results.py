"""HDF5 result files: written chunk by chunk during a run, read back without rattle too.

A netCDF-4 / CF-1.8 file that stays plain HDF5: every dataset carries ``units`` (UDUNITS
spelling) and ``long_name`` attributes; ``/time`` is the coordinate variable of the
dimension ``time`` that every signal and state uses; each pair's contact records lie on a
dimension of their own, ``contact_record``, numbered by its coordinate; no attribute is a
boolean (netCDF has none). ``xarray.open_datatree(path)`` opens the whole file (each group
sees ``time``: ``dt["signals/mesh1"].sel(time=slice(a, b))``), with the h5netcdf or the
netCDF4 engine; ``rattle.load(path)`` reads it into numpy arrays. Layout (format 4)::

    /                       attrs: format, Conventions, title, source, rattle_version,
                                   numpy_version, numba_version, h5py_version, created,
                                   model_name, complete (0/1), status, t_start, t_end (the
                                   effective ones: --t-end included), samples_written
    /time                   (n,) s
    /signals/BLOCK/OUTPUT   (n,) recorded outputs; attrs also max / min over solver steps
    /states/NAME/STATE      (n,) the state vector (DOF positions and speeds, internal states,
                                 energy ledger)
    /events/PAIR/contact_record  (m,) the number of each contact (0, 1, ...): the
                                 coordinate of the pair's dimension contact_record
    /events/PAIR/entry_time (m,) s, one row per contact of a clearance element (backlash
                                 pair): the time of entry (``time`` in format 3)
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
import datetime as _dt
import os
import queue
import threading
import time

import numpy as np

from . import h5fast
from .chunkio import deflate, fits
from .impacts import COLUMNS
from .ncdim import LIBVER, attach, coordinate, index, udunits
from .reading import Results, load_results  # noqa: F401 (the reader, re-exported)

FORMAT = "rattle-result/4"

#: the file's names of the contact-record columns that differ from the loop's (impacts.COLUMNS);
#: an entry time named ``time`` would shadow the samples' coordinate in every netCDF reader
FILE_COLUMN = {"time": "entry_time"}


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

    def __init__(self, block, datasets):
        self.block = block
        self.datasets = datasets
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
            ds[n0:] = col[:k]
        rest = [c[k:] for c in cols]
        self.parts = [rest] if len(rest[0]) else []
        self.n -= k


class _Samples(_Pending):
    """The rows of every sample dataset (time, signals, states), kept until they fill whole
    HDF5 chunks, then stored all datasets at once.

    The datasets are created as long as the run's samples (``n_alloc``), so storing a chunk
    resizes nothing (a resize costs as much as the write, per dataset). Compressed here
    (``direct``), a chunk of every dataset is shuffled in one numpy pass over the block of
    rows and each dataset's part deflated and stored as HDF5's filters would have
    (:mod:`.chunkio`)."""

    def __init__(self, block, datasets, direct):
        super().__init__(block, datasets)  # its parts: (rows, datasets) arrays
        self.ids = [d.id for d in datasets]
        self.direct = direct
        self.written = 0  # rows stored

    def add(self, t, sigs, states):
        if len(t):
            self.parts.append(np.column_stack((t, sigs, states)))
            self.n += len(t)

    def store(self, final=False):
        k = self.ready(final)
        if k == 0:
            return
        rows = self.parts[0] if len(self.parts) == 1 else np.concatenate(self.parts)
        n0 = self.written
        if n0 + k > self.datasets[0].shape[0]:  # more samples than foreseen: grow them all
            for ds in self.datasets:
                ds.resize((n0 + k,))
        if self.direct:
            for j0 in range(0, k, self.block):
                self._store_chunk(n0 + j0, rows[j0:j0 + self.block])
        else:
            for j, ds in enumerate(self.datasets):
                ds[n0:n0 + k] = rows[:k, j]
        rest = rows[k:]
        self.parts = [rest] if len(rest) else []
        self.n -= k
        self.written += k

    def _store_chunk(self, start, rows):
        """One HDF5 chunk of every dataset from ``rows`` (at most a chunk of them; a last,
        short one padded with NaN beyond the samples, which the final resize cuts off)."""
        if len(rows) < self.block:
            rows = np.concatenate([rows, np.full((self.block - len(rows), rows.shape[1]),
                                                 np.nan)])
        # HDF5's shuffle of every column at once: (dataset, byte of a value, sample)
        shuffled = np.ascontiguousarray(rows.T).view(np.uint8).reshape(
            rows.shape[1], self.block, 8).transpose(0, 2, 1).copy()
        where = (start,)
        for ds_id, part in zip(self.ids, shuffled):
            ds_id.write_direct_chunk(where, deflate(part))

    def shrink(self):
        """Cut every dataset to the samples stored (a run that ended early)."""
        if self.datasets[0].shape[0] != self.written:
            for ds in self.datasets:
                ds.resize((self.written,))


def _version(lib):
    from importlib import metadata

    try:
        return metadata.version(lib)
    except metadata.PackageNotFoundError:  # pragma: no cover
        return "?"


def _split(name):
    head, _, tail = name.partition(".")
    return head, tail or "value"


def _event_column(cls, name):
    """(dtype, units, long_name) of a contact-record column of a clearance block type."""
    xdot = udunits(f"{cls.clearance_unit}/s")
    force = next(iter(cls.outputs), None)
    return {
        "time": ("f8", "s", "time of entry into contact (the run's start for a contact "
                 "closed then)"),
        "velocity": ("f8", xdot, "Xdot at the entry (signed; NaN: closed at the start)"),
        "exit_time": ("f8", "s", "time of exit from contact (NaN: still closed at the end)"),
        "exit_velocity": ("f8", xdot, "Xdot at the exit (signed)"),
        "peak_force": ("f8", udunits(force.unit) if force else "1",
                       f"peak |{force.name if force else 'force'}| of the contact"),
        "flank": ("i1", "1", "+1 drive flank (X = +b/2), -1 coast flank (X = -b/2)"),
    }[name]


def _write_model(mg, model):
    """``/model``: the model file's text, what else shaped the run (the overrides, the
    plugins' code by file and hash) and every resolved parameter in SI."""
    mg.create_dataset("yaml", data=model.text)
    mg["yaml"].attrs["long_name"] = "text of the model file as run"
    mg.attrs["overrides"] = list(model.overrides)
    mg.attrs["plugins"] = [p[0] for p in model.plugins]
    mg.attrs["plugin_files"] = [p[1] for p in model.plugins]
    mg.attrs["plugin_sha1"] = [p[2] for p in model.plugins]
    pg = mg.require_group("parameters")
    for name, spec in model.blocks.items():
        bg = h5fast.group(pg, name)
        h5fast.text_attr(bg, "type", spec.cls.name)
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
            ds = h5fast.array(bg, prm.name, arr, udunits(prm.unit), prm.doc)
            # an array's axes get dimensions of their own (a table's rows and columns), so
            # that netCDF readers see no anonymous ("phony") dimensions
            for axis, (dim, what) in enumerate(_axes(prm.name, arr.ndim)):
                attach(index(bg, dim, arr.shape[axis], f"{what} of {prm.name}"), [ds], axis)


def _axes(name, ndim):
    """(dimension name, what it numbers) of each axis of an array parameter ``name``."""
    if ndim == 1:
        return [(f"{name}_index", "entry")]
    if ndim == 2:
        return [(f"{name}_row", "row"), (f"{name}_column", "column")]
    return [(f"{name}_axis{k}", f"index {k}") for k in range(ndim)]


class ResultWriter:
    """Writes a result file chunk by chunk; :meth:`submit` hands a chunk to a writer thread.

    The integration loop runs without the GIL, so while it computes the next chunk the
    thread stores (and compresses) the previous one: writing is off the solve path. The
    queue is bounded, so a slow disk holds the solver back instead of filling the memory.
    """

    def __init__(self, path, model, layout, recorded, version, chunk, compression=None,
                 scenario=None, n_samples=0):
        import h5py

        self.path = path
        self._last_seq = -1
        self.write_time = 0.0
        self.error = None
        self._queue = None
        self._thread = None
        folder = os.path.dirname(os.path.abspath(path))
        header = HEADER_RESERVE + 2 * len(model.text.encode())  # the model's text is in it
        if _room(folder, None) < header + CLOSE_RESERVE:  # before HDF5 sees a byte
            raise DiskFull(f"no room for the file's header ({_room(folder, None) / 1e6:.2f} "
                           f"MB left on the disk or under the file-size limit)")
        # HDF5 keeps up to 1 MB of chunks per dataset by default, and partly written chunks
        # of extensible datasets were seen to pile up far beyond it (the RSS grew with the
        # run's length): a cache of four chunks per dataset keeps the memory flat
        self.f = h5py.File(path, "w", libver=LIBVER, rdcc_nbytes=4 * 8 * max(16, chunk),
                           rdcc_w0=1.0)
        # the header (about 0.2 s of HDF5 calls for the reference model) is written by the
        # writer thread while the solver runs, or at the first chunk without a thread
        self._header = (model, layout, recorded, version, chunk, compression, scenario,
                        n_samples)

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

    def _create(self, model, layout, recorded, version, chunk, compression, scenario,
                n_samples):
        """The header: attributes, every dataset (empty), the model's text and values."""
        self._root_attrs(model, version, scenario or model.scenario)  # the effective one
        self.block = max(16, chunk)  # samples per HDF5 chunk: written only whole
        opts = dict(maxshape=(None,), chunks=(self.block,),
                    **COMPRESSION[compression or DEFAULT_COMPRESSION])
        self._create_samples(layout, recorded, opts, max(n_samples, 0))
        self._create_events(layout, dict(opts, chunks=(EVENT_BLOCK,)))
        _write_model(self.f.require_group("model"), model)
        self.f.flush()

    def _root_attrs(self, model, version, scenario):
        f = self.f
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
        f.attrs["t_start"] = scenario["t_start"]
        f.attrs["t_end"] = scenario["t_end"]
        f.attrs["samples_written"] = np.int64(0)

    def _create_samples(self, layout, recorded, opts, n_alloc):
        """``/time`` (the coordinate of the dimension ``time``), every signal and state: as
        long as the run's samples already (filled with NaN until written), so that storing a
        chunk resizes nothing; a run that ends early cuts them (:meth:`finish`)."""
        f = self.f
        opts = dict(opts, shape=(n_alloc,), dtype="f8", fillvalue=np.nan)
        self.time = coordinate(f, "time", None, udunits("s"), "time axis of the samples",
                               **opts)
        self.time.attrs["axis"] = "T"
        self.time.attrs["standard_name"] = "time"
        groups = {}  # signals/BLOCK, states/NAME: made once each
        self.sig = [self._sample(f.require_group("signals"), s.name, s.unit, s.description,
                                 groups) for s in recorded]
        self.states = [self._sample(f.require_group("states"), name, unit, f"state {name}",
                                    groups)
                       for name, unit in zip(layout.state_names, layout.state_units)]
        attach(self.time, self.sig + self.states)
        # every sample dataset is float64 with the same creation options: one check serves
        self._samples = _Samples(self.block, [self.time, *self.sig, *self.states],
                                 direct=fits(self.time, self.block))

    def _sample(self, parent, name, unit, long_name, groups):
        g, n = _split(name)
        key = f"{parent.name}/{g}"
        if key not in groups:
            groups[key] = h5fast.group(parent, g)
        return h5fast.dataset_like(groups[key], n, self.time, udunits(unit), long_name)

    def _create_events(self, layout, opts):
        """``/events/PAIR``: one row per contact on the pair's dimension ``contact_record``,
        numbered by its coordinate; the columns of :data:`COLUMNS`."""
        self.events = []
        ev = self.f.require_group("events")
        first = {}  # column -> the first pair's dataset, which the others are made like
        for i in layout.clearances:
            kb = layout.kernels[i]
            g = h5fast.group(ev, kb.name)
            h5fast.text_attr(g, "long_name", f"contacts of clearance element {kb.name} "
                             f"({kb.spec.cls.name}), one row per contact")
            number = index(g, "contact_record", 0, "number of the contact (0: the first)",
                           **opts)
            dsets = [number]
            for name in COLUMNS:  # the order of the loop's record columns
                dtype, unit, long_name = _event_column(kb.spec.cls, name)
                column = FILE_COLUMN.get(name, name)
                if name in first:
                    ds = h5fast.dataset_like(g, column, first[name], unit, long_name)
                else:
                    ds = first[name] = g.create_dataset(column, shape=(0,), dtype=dtype,
                                                        **opts)
                    ds.attrs["units"] = unit
                    ds.attrs["long_name"] = long_name
                dsets.append(ds)
            attach(number, dsets[1:])
            h5fast.number_attr(g, "written", np.int64(0))
            self.events.append((g, dsets))
        self._ev = [_Pending(EVENT_BLOCK, dsets) for _, dsets in self.events]
        self._ev_count = [0] * len(self.events)  # contacts handed over, per pair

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
            n = self._samples.written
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
        self._samples.add(t, sigs, states)
        rows, pair = events
        for c, pend in enumerate(self._ev):
            m = pair == c
            if m.any():
                k0, k = self._ev_count[c], int(np.count_nonzero(m))
                pend.add([np.arange(k0, k0 + k, dtype=np.int64),
                          *(rows[m, j] for j in range(len(COLUMNS)))])
                self._ev_count[c] = k0 + k
        n_ev = sum(p.ready(final) for p in self._ev)
        n = self._samples.ready(final)
        if n == 0 and n_ev == 0 and not final:
            return
        self._check_room(n, n_ev)
        self._samples.store(final)
        for pend in self._ev:
            pend.store(final)
        if final:
            self._samples.shrink()
        self.f.flush()
        # modify: rewritten in place, never deleted and created again (a crash between the
        # two would lose the watermark)
        self.f.attrs.modify("samples_written", self._samples.written)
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
                h5fast.number_attr(ds, "max", float(mx))
                h5fast.number_attr(ds, "min", float(mn))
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
