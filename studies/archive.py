"""The study archive of ``rattle sweep`` (written by the client only) and its reader.

Archive layout (HDF5, written by the client as ``ARCHIVE.h5.part``, renamed to
``ARCHIVE.h5`` when every run is done)::

    /                      attrs: format (rattle-study/2), rattle_version, created,
                                  study_name, model_name, n_runs, n_done (rows of
                                  status ok or failed), complete, status
                                  (running, complete, interrupted, or incomplete: every
                                  run was tried but some were lost); complete is 0/1
    /study                 attrs: fingerprint, design, n_points, n_runs, ensemble_size,
                                  ensemble_seed, perturb_path, perturb_scale, perturb_unit,
                                  metrics, save_series, design_n, design_seed
                                  (lhs, sobol, halton), lhs_n, lhs_seed (lhs)
    /study/yaml            the study file's text; attr file
    /study/model_yaml      the base model file's text; attrs: file, overrides (the fixed ones)
    /study/points/point    the coordinate of the dimension point: 0, 1, ... n_points - 1
    /study/points/PATH     (point,) the design: each varied parameter in SI, attr units
    /summary/run           the coordinate of the dimension run: the row number (the run_id
                           of the row once the archive is complete and sorted)
    /summary/COLUMN        (run,) one dataset per column, one row per finished run:
        run_id, point, member           int64
        PATH                            each varied parameter, SI (attr unit); text for
                                        choice / text parameters, JSON for lists / tables
        perturbation                    the ensemble offset of perturb.path (attr unit)
        status                          "ok", "failed" (the model's error: bad input of
                                        that run, a solver failure) or "lost" (its
                                        worker process died or the connection to it
                                        was lost: not the model's fault)
        error                           the error message of a failed or lost run
                                        ("" if ok)
        wall_time, solve_time           s: the whole task in the worker, and the solve
        steps                           solver steps (-1 if failed)
        cache                           "hit" when the worker loaded the compiled system
                                        from numba's on-disk cache, "miss" if it compiled
        worker, worker_rss              pid and resident memory (B) of the worker process
        PAIR.METRIC                     rattle metrics (rattle.post.metrics.flat_metrics),
                                        attr unit; NaN where a run failed
        final.DOF.omega                 final speed of every degree of freedom
    /runs/NNNN/...         only with save_series: time (the coordinate of the group's
                           dimension time), signals/BLOCK/OUTPUT (attr units) and
                           events/PAIR/{contact_record, entry_time, flank, velocity,
                           exit_time, exit_velocity, peak_force} of run NNNN

Every dataset has ``units`` and ``long_name`` (format 1: ``unit`` and ``description``) and
every axis a named netCDF dimension: ``xarray.open_datatree(ARCHIVE)`` opens it with the
h5netcdf or the netCDF4 engine.

Rows are appended (and flushed) the moment each run ends, in the order the runs finish;
the complete archive is sorted by run_id. ``--resume`` opens ``ARCHIVE.h5.part``, keeps
every row of status ok or failed and runs the run_ids that are missing or lost (a lost run's
row is overwritten in place by its new result). An archive with lost rows stays
``ARCHIVE.h5.part`` (status incomplete) until ``--resume`` has run them. Read the
summary with :func:`load_summary` (numpy arrays; ``.to_frame()`` for pandas), the whole
archive with :func:`load_study` (``rattle.load``), or with plain h5py:
``{k: f["summary"][k][()] for k in f["summary"]}``. While a study runs, HDF5
file locking keeps readers out of the ``.part`` file; ``HDF5_USE_FILE_LOCKING=FALSE`` lets
you peek.
"""
import datetime as _dt
import json
import math

import numpy as np

from ..core.errors import ModelError
from ..core.ncdim import LIBVER, attach, coordinate, index, udunits
from ..core.reading import units_of
from .study import COLUMN_DOC, FORMAT, INT_COLUMNS, TEXT_COLUMNS, _column_value

#: the archive formats this reader reads: 2 (netCDF dimensions, ``units``), 1
READ_FORMATS = (FORMAT, "rattle-study/1")
from .execution import METRIC_UNITS


class Archive:
    """The study archive, open for appending rows (see the module doc for the layout)."""

    def __init__(self, f, path):
        self.f = f
        self.path = str(path)
        self.summary = f["summary"] if f.mode == "r" else f.require_group("summary")
        self.columns = {k: self.summary[k] for k in self.summary}
        self.row = self.columns.pop("run", None)  # the coordinate (format 2)
        self.n = min((ds.shape[0] for ds in self.columns.values()), default=0)
        for ds in self._datasets():  # a row torn by a killed process is dropped
            if ds.shape[0] != self.n and f.mode != "r":
                ds.resize((self.n,))
                if ds is self.row:
                    ds[:] = np.arange(self.n)
        self._lost_rows = self._find_lost()
        self.n_final = self.n - len(self._lost_rows)  # rows of status ok or failed
        self.width = max(4, len(str(max(int(f.attrs.get("n_runs", 1)) - 1, 1))))

    @classmethod
    def create(cls, path, study, version, metric_units):
        """A new archive for ``study`` with the columns known before the first run."""
        import h5py

        try:
            f = h5py.File(path, "w", libver=LIBVER)
        except OSError as exc:
            raise ModelError(f"cannot create the archive: {exc}", str(path), None,
                             "--output") from None
        f.attrs["format"] = FORMAT
        f.attrs["rattle_version"] = version
        f.attrs["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        f.attrs["study_name"] = study.name
        f.attrs["model_name"] = study.model_name
        f.attrs["n_runs"] = study.n_runs
        f.attrs["n_done"] = 0
        f.attrs["complete"] = np.int8(0)  # 0/1: netCDF has no boolean
        f.attrs["status"] = "running"
        sg = f.create_group("study")
        y = sg.create_dataset("yaml", data=study.text)
        y.attrs["long_name"] = "text of the study file"
        y.attrs["file"] = study.file
        ens = study.ensemble
        attrs = {"fingerprint": study.fingerprint(), "design": study.design,
                 "n_points": study.n_points, "n_runs": study.n_runs,
                 "ensemble_size": ens.size, "ensemble_seed": ens.seed,
                 "perturb_path": ens.path or "", "perturb_scale": ens.scale,
                 "perturb_unit": ens.unit, "metrics": json.dumps(study.metrics),
                 "save_series": json.dumps(study.save_series)}
        if study.design in ("lhs", "sobol", "halton"):
            attrs.update(design_n=study.options["n"], design_seed=study.options["seed"])
            if study.design == "lhs":  # the names of archives before sobol and halton
                attrs.update(lhs_n=study.options["n"], lhs_seed=study.options["seed"])
        for k, v in attrs.items():
            sg.attrs[k] = v
        m = sg.create_dataset("model_yaml", data=study.model_text)
        m.attrs["long_name"] = "text of the base model file"
        m.attrs["file"] = study.model_file
        m.attrs["overrides"] = list(study.fixed)
        pg = sg.create_group("points")
        point = index(pg, "point", study.n_points, "number of the design point")
        for j, p in enumerate(study.params):
            vals = [_column_value(p, pt[j]) for pt in study.points]
            data = np.asarray(vals, dtype=float) if _numeric(vals) else \
                np.asarray([str(v) for v in vals], dtype=h5py.string_dtype())
            ds = pg.create_dataset(p.path, data=data)
            ds.attrs["units"] = udunits(p.unit)
            ds.attrs["long_name"] = f"design values of {p.path} (SI)"
            attach(point, [ds])
        index(f.require_group("summary"), "run", 0, "row number (the run_id once the "
              "archive is complete)", maxshape=(None,), chunks=(256,))
        self = cls(f, path)
        for name, (unit, doc) in COLUMN_DOC.items():
            self._column(name, unit, doc, "i8" if name in INT_COLUMNS else
                         ("str" if name in TEXT_COLUMNS else "f8"))
        for j, p in enumerate(study.params):
            numeric = _numeric([_column_value(p, pt[j]) for pt in study.points])
            self._column(p.path, p.unit, f"varied parameter {p.path} (SI)",
                         "f8" if numeric else "str")
        if ens.path:
            self._column("perturbation", ens.unit, f"ensemble offset of {ens.path}", "f8")
        for name, unit in metric_units.items():
            self._column(name, unit, "rattle metric (rattle.post.metrics)", "f8")
        f.flush()
        return self

    @classmethod
    def open(cls, path, study, mode="a"):
        """Reopen an archive of the same study: to resume it (mode "a"), or to read it."""
        import h5py

        try:
            f = h5py.File(path, mode)
        except OSError as exc:
            raise ModelError(f"cannot open the archive to resume it ({exc}); it may be "
                             f"damaged or open in another process", str(path)) from None
        if f.attrs.get("format") != FORMAT or "study" not in f:
            f.close()
            raise ModelError("not a rattle study archive", str(path))
        if f["study"].attrs.get("fingerprint") != study.fingerprint():
            f.close()
            raise ModelError("the archive was written by a different study (its design, "
                             "model or options changed): --resume needs the same study; "
                             "write to another -o ARCHIVE, or delete this one",
                             str(path))
        self = cls(f, path)
        if mode != "r":
            f.attrs["status"] = "running"
        return self

    def _datasets(self):
        """Every dataset of the summary: its columns and the coordinate ``run``."""
        return list(self.columns.values()) + ([self.row] if self.row is not None else [])

    def _statuses(self):
        if self.n == 0 or "run_id" not in self.columns or "status" not in self.columns:
            return [], []
        return (self.columns["run_id"][:self.n], self.columns["status"].asstr()[:self.n])

    def _find_lost(self):
        """{run_id: row} of the rows of lost runs (overwritten when the run is redone)."""
        ids, st = self._statuses()
        return {int(i): k for k, (i, s) in enumerate(zip(ids, st)) if s == "lost"}

    def done(self):
        """run_ids already in the archive with a final status (ok or failed); lost runs and
        missing ones are still to run."""
        ids, st = self._statuses()
        return {int(i) for i, s in zip(ids, st) if s in ("ok", "failed")}

    def failed(self):
        """How many rows have status failed."""
        return int(sum(s == "failed" for s in self._statuses()[1]))

    def lost(self):
        """How many rows have status lost (to run again with --resume)."""
        return int(sum(s == "lost" for s in self._statuses()[1]))

    def _column(self, name, unit, doc, dtype):
        import h5py

        if name in self.columns:
            return self.columns[name]
        dt = h5py.string_dtype() if dtype == "str" else dtype
        fill = "" if dtype == "str" else (-1 if dtype == "i8" else math.nan)
        ds = self.summary.create_dataset(name, shape=(self.n,), maxshape=(None,), dtype=dt,
                                         chunks=(256,))
        if self.n:
            ds[:] = np.full(self.n, fill, dtype=object if dtype == "str" else dtype)
        ds.attrs["units"] = udunits(unit)
        ds.attrs["long_name"] = doc
        if self.row is not None:
            ds.dims[0].attach_scale(self.row)
        self.columns[name] = ds
        return ds

    def add(self, row, series=None):
        """Append one finished run (and its series) and flush: nothing is lost after.

        A run that has a row of status lost (from an earlier call) gets that row
        overwritten, its status written last: a process killed in the middle leaves the
        row lost, to be run again."""
        rid = int(row["run_id"])
        if series is not None:
            self._write_series(rid, row, series)
        for name, v in row.items():
            if name not in self.columns:
                kind = "str" if isinstance(v, str) else "f8"
                unit = METRIC_UNITS.get(name.rpartition(".")[2], "")
                self._column(name, unit, "rattle metric (rattle.post.metrics)", kind)
        k = self._lost_rows.pop(rid, None)
        new = k is None
        if new:
            k = self.n
        names = [c for c in self.columns if c != "status"] + ["status"]
        if new and self.row is not None:
            self.row.resize((k + 1,))
            self.row[k] = k
        for name in names:
            ds = self.columns[name]
            v = row.get(name)
            if v is None:
                v = "" if ds.dtype.kind == "O" else (-1 if ds.dtype.kind == "i" else math.nan)
            if new:
                ds.resize((k + 1,))
            ds[k] = v
        if new:
            self.n = k + 1
        if row.get("status") == "lost":
            self._lost_rows[rid] = k
        else:
            self.n_final += 1
        self.f.attrs["n_done"] = self.n_final
        self.f.flush()

    def run_group(self, run_id):
        return f"runs/{run_id:0{self.width}d}"

    def _write_series(self, rid, row, series):
        """``/runs/NNNN``: the run's time (the group's dimension ``time``), signals and
        contact records (on their dimension ``contact_record``)."""
        from ..core.results import FILE_COLUMN, _split

        name = self.run_group(rid)
        if name in self.f:
            del self.f[name]
        g = self.f.require_group(name)
        g.attrs["run_id"] = rid
        g.attrs["point"] = int(row["point"])
        g.attrs["member"] = int(row["member"])
        opts = dict(compression="gzip", compression_opts=4, shuffle=True)
        time = coordinate(g, "time", series["time"], "s", "time axis of the samples", **opts)
        signals = []
        for sig, arr in series["signals"].items():
            blk, out = _split(sig)
            ds = g.require_group("signals").require_group(blk).create_dataset(out, data=arr,
                                                                               **opts)
            ds.attrs["units"] = udunits(series["units"].get(sig, ""))
            ds.attrs["long_name"] = sig
            signals.append(ds)
        attach(time, signals)
        for pair, ev in series["events"].items():
            eg = g.require_group("events").require_group(pair)
            units = series.get("event_units", {}).get(pair, {})
            number = index(eg, "contact_record", len(next(iter(ev.values()), ())),
                           "number of the contact (0: the first)")
            attach(number, [self._event_column(eg, FILE_COLUMN.get(k, k), arr,
                                               units.get(k, "")) for k, arr in ev.items()])

    @staticmethod
    def _event_column(group, name, data, unit):
        ds = group.create_dataset(name, data=data)
        ds.attrs["units"] = udunits(unit)
        ds.attrs["long_name"] = name.replace("_", " ")
        return ds

    def drop_orphan_series(self):
        """Delete /runs groups of runs that have no summary row (killed mid-write)."""
        if "runs" not in self.f:
            return
        done = self.done()
        for key in list(self.f["runs"]):
            if int(key) not in done:
                del self.f["runs"][key]

    def sort(self):
        """Reorder every summary column by run_id."""

        if self.n < 2:
            return
        order = np.argsort(self.columns["run_id"][()], kind="stable")
        if np.all(order == np.arange(self.n)):
            return
        for ds in self.columns.values():
            ds[...] = ds[()][order]

    def close(self, status, complete=False):
        f = self.f
        if complete:
            self.sort()
        f.attrs["status"] = status
        f.attrs["complete"] = np.int8(bool(complete))
        f.attrs["n_done"] = self.n_final
        f.close()


def _numeric(values):
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


class Summary(dict):
    """The summary table: {column: numpy array}, in run_id order; ``units``; a DataFrame."""

    units: dict
    attrs: dict

    def to_frame(self):
        """The table as a pandas DataFrame (needs pandas)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("to_frame() needs pandas (pip install pandas); the table is "
                              "also this dict of numpy arrays") from None
        return pd.DataFrame(dict(self))


def load_summary(path, frame=False):
    """Read an archive's summary table: a :class:`Summary` (dict of numpy arrays, sorted by
    run_id, with ``.units`` and ``.attrs``), or a pandas DataFrame when ``frame=True``."""
    import h5py

    with h5py.File(path, "r") as f:
        if f.attrs.get("format") not in READ_FORMATS:
            raise ModelError("not a rattle study archive", str(path))
        out = Summary()
        out.units = {}
        for k, ds in f["summary"].items():
            if k == "run":  # the coordinate: the row numbers
                continue
            if ds.dtype.kind == "O":
                out[k] = np.array(ds.asstr()[()], dtype=str)
            else:
                out[k] = ds[()]
            out.units[k] = units_of(ds)
        out.attrs = dict(f.attrs)
    if "run_id" in out and out["run_id"].size:
        order = np.argsort(out["run_id"], kind="stable")
        for k in list(out):
            out[k] = out[k][order]
    return out.to_frame() if frame else out
