"""Model files: YAML in, a checked :class:`Model` out (parameters converted to SI).

Layout of a model file::

    rattle: 1                      # format version
    name: demo
    plugins: [./my_blocks.py]      # optional plugin files or modules
    parameters: {gear: 1}          # optional named values; "$gear" refers to one
    blocks:
      flywheel: {type: inertia, J: 0.12 kg m^2}
      shaft: {type: spring_damper, k: 3.1e4, c: 2, connect: {a: flywheel, b: hub}}
      engine: {type: engine, connect: {flange: flywheel}, inputs: {throttle: pedal.value}}
    initial:
      steady: {body: flywheel, omega: 1000 rpm}   # every body at its kinematic speed
      hub: {theta: 0.001}                          # or per body (theta, omega)
    scenario: {t_end: 1 s, sample_rate: 10 kHz}
    solver: {method: dopri5, rtol: 1e-7}
    record: all                                    # or a list of block.output names

A table of a source may be read from a measured CSV or MDF4 file relative to the model
file (``table: {file: bench.csv, x: time, y: torque}``, :mod:`rattle.core.tablefile`).
Every error names the file, the line and the field.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import difflib
import math
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from . import plausible, registry
from .block import Body, Param, REQUIRED, ParamError
from .errors import ImplausibleValue, ModelError, ModelErrors
from .units import UnitMismatch, to_si
from .yamlio import LineDict, load_text, read_text

if TYPE_CHECKING:
    import os
    from collections.abc import Iterable

    from .block import Block

TOP_KEYS = ("rattle", "name", "description", "plugins", "parameters", "blocks", "initial",
            "scenario", "solver", "record")

SCENARIO_FIELDS = {
    # name: (unit, default, low, low_open)
    "t_end": ("s", 1.0, 0.0, True),
    "t_start": ("s", 0.0, -math.inf, False),
    "sample_rate": ("Hz", 1000.0, 0.0, True),
}

SOLVER_FIELDS = {
    "rtol": ("1", 1e-7, 0.0, True),  # chosen by benchmarks/convergence.py
    "step": ("s", None, 0.0, True),
    "max_step": ("s", None, 0.0, True),
    "first_step": ("s", None, 0.0, True),
    # > 0: cap the step at this fraction of the shortest contact (0: no cap, the default)
    "max_step_fraction": ("1", 0.0, 0.0, False),
    "angle_scale": ("rad", 1e-3, 0.0, True),
    "length_scale": ("m", 1e-3, 0.0, True),
    "speed_scale": ("rad/s", 1.0, 0.0, True),
    "state_scale": ("1", 1.0, 0.0, True),
    # an entry into contact is an impact when 1/2 m_eq Xdot^2 reaches this (docs/physics.md
    # section 11.1: the entries below it are the micro re-contacts of a gear on its flank)
    "impact_energy": ("J", 1e-7, 0.0, False),
    "event_xtol": ("1", 1e-6, 0.0, True),
    "chunk": ("1", 4096, 16, False),
    "max_events": ("1", 65536, 16, False),
    "beta": ("1", 0.04, 0.0, False),  # PI step control (Hairer); 0: I control
    # a run that would need more steps fails at once, naming the state that limits the step
    "max_steps": ("1", 1e8, 1.0, False),
}
#: upper bounds (inclusive) of scenario and solver settings that have one: a relative
#: tolerance above 0.1 controls nothing (rtol: 1 is a 100 % error per step); a fraction of
#: the shortest contact is at most 1
UPPER_BOUNDS = {"solver.rtol": 0.1, "solver.max_step_fraction": 1.0}
# solver settings that are words: name -> (choices, default)
SOLVER_CHOICES = {
    "method": (("dopri5", "rk4"), "dopri5"),
    # speeds and internal states: atol + rtol max(|y|, |y_new|) (relative) or atol alone
    "speed_error": (("relative", "absolute"), "relative"),
    # the energy ledger's two states: outside the error norm, or in it (scale 1 J)
    "ledger_error": (("excluded", "in_norm"), "excluded"),
    # true peaks (max / min over every accepted step) of every block output
    "peaks": (("on", "off"), "on"),
}
METHODS = SOLVER_CHOICES["method"][0]
#: settings of earlier versions, and what replaced them
REMOVED_SOLVER = {
    "chatter": "solver.chatter was removed: every contact is recorded now, and an entry is "
               "an impact when its energy 1/2 m_eq Xdot^2 reaches solver.impact_energy",
}

#: most samples one run may write, (t_end - t_start) * sample_rate, unless the caller allows
#: more (``rattle run --max-samples N``): 1e7 samples of a 20-signal model are 1.6 GB of
#: file; a mistyped t_end or sample_rate is refused before anything runs
MAX_SAMPLES = 10_000_000


def check_samples(scenario: dict[str, float], max_samples: float | None = MAX_SAMPLES,
                  t_end: float | None = None) -> str | None:
    """An error text if the run would write more than ``max_samples`` samples, else None."""
    t0 = scenario["t_start"]
    t1 = scenario["t_end"] if t_end is None else t_end
    n = (t1 - t0) * scenario["sample_rate"]
    if max_samples is not None and not n <= max_samples:
        return (f"the run would write {n:.3g} samples ({t1 - t0:.6g} s at "
                f"{scenario['sample_rate']:.6g} Hz), more than the limit of {max_samples:.3g}; "
                f"lower t_end or sample_rate, or allow it with --max-samples {math.ceil(n):d}"
                if math.isfinite(n) else
                f"the run would write {n} samples; lower t_end or sample_rate")
    return None


@dataclass
class BlockSpec:
    name: str
    cls: type[Block]
    values: dict[str, Any]  # resolved SI values
    connect: dict[str, str]  # port name -> body name
    inputs: dict[str, tuple[str, str, int | None]]  # input name -> (block, output, line)
    initial: dict[str, float]  # internal state name -> value
    line: int | None = None
    constants: dict[str, float] = field(default_factory=dict)  # input name -> constant value (SI)


@dataclass
class Model:
    file: str
    text: str
    name: str
    blocks: dict[str, BlockSpec]  # name -> BlockSpec (in file order)
    parameters: dict[str, Any]
    initial: dict[str, Any]  # body name -> {"theta": v, "omega": v}; "steady": (body, omega)
    scenario: dict[str, float]
    solver: dict[str, Any]
    record: str | list[str]  # "all" or list of names
    overrides: list[str] = field(default_factory=list)
    # "scenario", "record", "record[i]" -> line (and "record_from": a --set of record)
    lines: dict[str, int | str | None] = field(default_factory=dict)
    # (as named, source file, sha1 of the file)
    plugins: list[tuple[str, str, str]] = field(default_factory=list)
    #: ImplausibleValue of each given value outside its parameter's typical range
    warnings: list[Any] = field(default_factory=list)

    def bodies(self) -> dict[str, BlockSpec]:
        return {n: b for n, b in self.blocks.items() if issubclass(b.cls, Body)}


class _Errors:
    """Collects input errors so that one pass reports all of them."""

    def __init__(self, file):
        self.file = file
        self.items = []
        self.warnings = []  # ImplausibleValue
        self.overridden = {}  # field -> the --set text that gave its value
        self.parameter_lines = {}  # model parameter -> its line in 'parameters:'

    def _where(self, message, line, field, file):
        """(message, file, line) of a report on ``field``: the --set that gave its value,
        if one did."""
        key = (field or "").split("[")[0]
        # a key inside an overridden value (blocks.drive.table.file) came from --set too
        if key.startswith("blocks."):
            key = next((k for k in self.overridden if key.startswith(k + ".")), key)
        if key in self.overridden:
            return f"{message} (from --set {self.overridden[key]})", "--set", None
        return message, file or self.file, line

    def add(self, message, line=None, field=None, file=None):
        message, file, line = self._where(message, line, field, file)
        self.items.append(ModelError(message, file, line, field))

    def warn(self, message, line=None, field=None):
        """A plausibility warning (an error under --strict), placed as ``add`` places one."""
        message, file, line = self._where(message, line, field, None)
        self.warnings.append(ImplausibleValue(message, file, line, field))

    def raise_if_any(self):
        if len(self.items) == 1:
            raise self.items[0]
        if self.items:
            raise ModelErrors(self.items)


_NAME = re.compile(r"^[A-Za-z_][\w-]*$")
_WIRE = re.compile(r"^[A-Za-z_][\w-]*\.[A-Za-z_][\w\[\]]*$")


def _suggest(word, options):
    close = difflib.get_close_matches(str(word), [str(o) for o in options], n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def parse_override(text: str) -> tuple[str, Any]:
    """``PATH=VALUE`` from ``--set``; VALUE is read as YAML (a number, a string, a list)."""
    if "=" not in text:
        raise ModelError("expected PATH=VALUE, e.g. mesh2.backlash=0.1mm", "--set", None, text)
    path, _, raw = text.partition("=")
    path = path.strip()
    if not path:
        raise ModelError("empty parameter path", "--set", None, text)
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        value = raw
    return path, value


def _apply_overrides(data, overrides, errs):
    """Write ``--set`` values into the raw YAML tree before anything is checked."""
    applied = []
    blocks = data.get("blocks") if isinstance(data.get("blocks"), dict) else {}
    params = data.get("parameters") if isinstance(data.get("parameters"), dict) else None
    for text in overrides:
        try:
            path, value = parse_override(text)
        except ModelError as exc:
            errs.items.append(exc)
            continue
        parts = path.split(".")
        if parts == ["record"]:  # --set "record=[mesh.force, idler.omega]" or record=all
            data["record"] = value
            errs.overridden["record"] = text
        elif len(parts) == 1:
            if params is None or parts[0] not in params:
                known = list(params or {})
                errs.add(f"no model parameter {parts[0]!r}{_suggest(parts[0], known)}; "
                         f"use BLOCK.PARAM for a block parameter", file="--set", field=path)
                continue
            params[parts[0]] = value
            errs.overridden[f"parameters.{parts[0]}"] = text
        elif parts[0] in ("scenario", "solver", "initial") and \
                not isinstance(data.setdefault(parts[0], LineDict()), dict):
            errs.add(f"'{parts[0]}' in the model is not a mapping", file="--set", field=path)
            continue
        elif parts[0] in ("scenario", "solver") and len(parts) == 2:
            section = data.setdefault(parts[0], LineDict())
            section[parts[1]] = value
            errs.overridden[path] = text
        elif parts[0] == "initial" and len(parts) == 3:
            section = data.setdefault("initial", LineDict())
            entry = section.setdefault(parts[1], LineDict())
            if not isinstance(entry, dict):
                errs.add(f"initial.{parts[1]} in the model is not a mapping", file="--set",
                         field=path)
                continue
            entry[parts[2]] = value
            errs.overridden[f"initial.{parts[1]}"] = text
            errs.overridden[path] = text
        elif len(parts) == 2 and parts[0] in blocks:
            if parts[1] in ("type", "connect", "inputs"):
                errs.add(f"--set cannot change {parts[1]!r}", file="--set", field=path)
                continue
            if not isinstance(blocks[parts[0]], dict):
                errs.add(f"block {parts[0]!r} in the model is not a mapping", file="--set",
                         field=path)
                continue
            blocks[parts[0]][parts[1]] = value
            errs.overridden[f"blocks.{path}"] = text
        else:
            errs.add(f"unknown parameter path {path!r}{_suggest(parts[0], list(blocks))}",
                     file="--set", field=path)
            continue
        applied.append(f"{path}={value}")
    return applied


def _substitute(value, parameters, errs, line, field):
    """Replace ``"$name"`` by the model parameter ``name`` (recursively in lists)."""
    if isinstance(value, str) and value.startswith("$"):
        key = value[1:]
        if key not in parameters:
            errs.add(f"unknown model parameter {value!r}{_suggest(key, list(parameters))}",
                     line, field)
            return None
        by_set = errs.overridden.get(f"parameters.{key}")
        if by_set is not None:  # an error on this field is then the --set's
            errs.overridden.setdefault(field, by_set)
        return parameters[key]
    if isinstance(value, list):
        return [_substitute(v, parameters, errs, line, field) for v in value]
    return value


def _convert(prm, raw, errs, line, field, base_dir=None, cls=None):
    """One parameter value from YAML to SI, or None after recording an error."""
    try:
        if prm.kind == "choice":
            if raw not in prm.choices:
                errs.add(f"{raw!r} is not one of {', '.join(prm.choices)}"
                         f"{_suggest(raw, prm.choices)}", line, field)
                return None
            return raw
        if prm.kind == "text":
            return str(raw)
        if prm.kind == "table":
            return _table(prm, raw, errs, line, field, base_dir, cls)
        if prm.kind == "list":
            if not isinstance(raw, (list, tuple)):
                raw = [raw]
            vals = [to_si(v, prm.unit) for v in raw]
            for v in vals:
                msg = prm.check_bounds(v)
                if msg:
                    errs.add(f"value {v:g} {msg}", line, field)
                    return None
            return vals
        value = to_si(raw, prm.unit)
        if prm.kind == "int":
            if value != int(value):
                errs.add(f"expected an integer, got {raw!r}", line, field)
                return None
            value = int(value)
        msg = prm.check_bounds(value)
        if msg:
            errs.add(f"value {raw!r} {msg}", line, field)
            return None
        return value
    except UnitMismatch as exc:
        errs.add(f"unit mismatch: {exc}", line, field)
    except ValueError as exc:
        errs.add(str(exc), line, field)
    return None


def _table(prm, raw, errs, line, field, base_dir, cls):
    """A table parameter as given (the block's resolve reads it), or, for ``{file: ...}``,
    the :class:`~rattle.core.tablefile.MeasuredTable` it names (None after an error)."""
    from . import tablefile

    if not tablefile.is_file_table(raw):
        return raw
    if prm.name not in getattr(cls, "measured_tables", ()):
        errs.add("a table from a file is not supported for this parameter; give its rows "
                 "inline", line, field)
        return None
    try:
        return tablefile.load(raw, base_dir)
    except tablefile.TableFileError as exc:
        errs.add(str(exc), _line_in(raw, exc.key, line), f"{field}.{exc.key}")
    return None


def _line_in(raw, key, line):
    """The line of ``key`` in the mapping ``raw`` (a LineDict), else ``line``."""
    return raw.line_of(key) if isinstance(raw, LineDict) and key in raw else line


def _check_typical(block, prm, value, given, written, errs, line):
    """Warn (errs.warn) if a given value of ``block.prm`` (SI ``value``, a list's entries
    each) lies outside ``prm.typical``. ``given``: the text in the block (``"$b"`` for a
    model parameter, whose line and --set the warning then names), ``written``: the value
    it stands for, as written."""
    if prm.typical is None or value is None:
        return
    label, field = f"{block}.{prm.name}", f"blocks.{block}.{prm.name}"
    if isinstance(given, str) and given.startswith("$"):
        label = f"{label} = {given}"
        line, field = errs.parameter_lines.get(given[1:], line), f"parameters.{given[1:]}"
    if prm.kind == "list":
        texts = written if isinstance(written, (list, tuple)) else [written]
        items = [(f"{label}[{i}]", v, t) for i, (v, t) in enumerate(zip(value, texts))]
    else:
        items = [(label, value, written)]
    for lab, v, text in items:
        message = plausible.outside(lab, prm, v, text)
        if message:
            errs.warn(message, line, field)
            return  # one warning per parameter


def _parse_block(name, raw, parameters, errs, line=None, base_dir=None):
    field0 = f"blocks.{name}"
    line = raw.line if isinstance(raw, LineDict) else line
    if not isinstance(raw, dict):
        errs.add("expected a mapping with at least 'type'", line, field0)
        return None
    type_name = raw.get("type")
    if type_name is None:
        errs.add("missing 'type'", line, field0)
        return None
    if not isinstance(type_name, str):
        errs.add(f"expected the name of a block type, got {type_name!r}; 'rattle blocks' lists "
                 f"the types", raw.line_of("type"), f"{field0}.type")
        return None
    cls = registry.get(type_name)
    if cls is None:
        known = sorted(registry.registry())
        errs.add(f"unknown block type {type_name!r}{_suggest(type_name, known)}; "
                 f"'rattle blocks' lists the types", raw.line_of("type"), f"{field0}.type")
        return None
    n_before = len(errs.items)
    declared = {p.name: p for p in cls.params}
    special = ("type", "connect", "inputs", "initial", "doc")
    values = {}
    for key in raw:
        if key in special:
            continue
        if key not in declared:
            errs.add(f"unknown parameter {key!r} of block type {type_name!r}"
                     f"{_suggest(key, list(declared))}", raw.line_of(key), f"{field0}.{key}")
    for prm in cls.params:
        f = f"{field0}.{prm.name}"
        pline = raw.line_of(prm.name)
        if prm.name in raw:
            v = _substitute(raw[prm.name], parameters, errs, pline, f)
            if v is None and raw[prm.name] is not None:
                continue  # an unknown $parameter: reported
            if v is None and prm.default is not None:  # null means "not given"
                errs.add("no value (null); " + (
                    f"this parameter is required [{prm.unit}]: {prm.doc}"
                    if prm.default is REQUIRED else
                    f"write a value, or leave the key out for the default {prm.default!r}"),
                    pline, f)
                continue
            values[prm.name] = None if v is None else _convert(prm, v, errs, pline, f,
                                                               base_dir, cls)
            _check_typical(name, prm, values[prm.name], raw[prm.name], v, errs, pline)
        elif prm.default is REQUIRED:
            errs.add(f"missing required parameter {prm.name!r} [{prm.unit}]: {prm.doc}", line, f)
        else:
            values[prm.name] = prm.default
    connect = {}
    rconn = raw.get("connect", {}) or {}
    if not isinstance(rconn, dict):
        errs.add("'connect' must map port names to bodies", raw.line_of("connect"),
                 f"{field0}.connect")
        rconn = {}
    ports = {p.name: p for p in cls.ports}
    for port, body in rconn.items():
        pl = rconn.line_of(port) if isinstance(rconn, LineDict) else line
        if port not in ports:
            errs.add(f"block type {type_name!r} has no port {port!r}"
                     f"{_suggest(port, list(ports)) or '; ports: ' + ', '.join(ports) or ''}",
                     pl, f"{field0}.connect.{port}")
            continue
        if isinstance(body, list):
            errs.add(f"port {port!r} is connected twice ({', '.join(map(str, body))}); a port "
                     f"joins exactly one body", pl, f"{field0}.connect.{port}")
            continue
        if not isinstance(body, str):
            errs.add("expected the name of a body", pl, f"{field0}.connect.{port}")
            continue
        connect[port] = body
    seen = {}
    for port, body in connect.items():
        if body in seen:
            errs.add(f"ports {seen[body]!r} and {port!r} both join body {body!r}: a {type_name} "
                     f"cannot act between a body and itself", raw.line_of("connect"),
                     f"{field0}.connect")
        seen.setdefault(body, port)
    if issubclass(cls, Body) and rconn:
        errs.add("a body has no ports to connect; connect the blocks to it instead",
                 raw.line_of("connect"), f"{field0}.connect")
    for port in ports:
        if port not in rconn:
            errs.add(f"port {port!r} is not connected", raw.line_of("connect"),
                     f"{field0}.connect.{port}")
    inputs = {}
    rin = raw.get("inputs", {}) or {}
    declared_in = {s.name: s for s in cls.inputs}
    if not isinstance(rin, dict):
        errs.add("'inputs' must map input names to BLOCK.OUTPUT", raw.line_of("inputs"),
                 f"{field0}.inputs")
        rin = {}
    constants = {}
    for key, src in rin.items():
        il = rin.line_of(key) if isinstance(rin, LineDict) else line
        if key not in declared_in:
            errs.add(f"block type {type_name!r} has no signal input {key!r}"
                     f"{_suggest(key, list(declared_in))}", il, f"{field0}.inputs.{key}")
            continue
        src = _substitute(src, parameters, errs, il, f"{field0}.inputs.{key}")
        if isinstance(src, str) and _WIRE.match(src):
            blk, _, out = src.partition(".")
            inputs[key] = (blk, out, il)
            continue
        try:  # a constant input: a number or a quantity
            constants[key] = to_si(src, declared_in[key].unit)
        except ValueError as exc:
            errs.add(f"expected BLOCK.OUTPUT or a constant value ({exc})", il,
                     f"{field0}.inputs.{key}")
    for s in cls.inputs:
        if s.name not in rin:
            if s.default is not None:
                constants[s.name] = float(s.default)
                continue
            errs.add(f"signal input {s.name!r} is not wired ({s.doc})", raw.line_of("inputs"),
                     f"{field0}.inputs.{s.name}")
    rinit = raw.get("initial", {}) or {}
    if len(errs.items) > n_before:
        return None
    try:
        values = cls.resolve(dict(values))
    except ParamError as exc:
        key, _, sub = exc.field.split("[")[0].partition(".")  # table.x: inside table
        for other in getattr(exc, "also", ()):  # a condition of two fields: either's --set
            by_set = errs.overridden.get(f"{field0}.{other}")
            if by_set is not None:
                errs.overridden.setdefault(f"{field0}.{key}", by_set)
        pline = _line_in(raw.get(key), sub, raw.line_of(key)) if sub else raw.line_of(key)
        errs.add(str(exc), pline, f"{field0}.{exc.field}")
        return None
    initial = {}
    states = {s.name: s for s in cls.internal_states(values)}
    for key, v in (rinit.items() if isinstance(rinit, dict) else []):
        base = key.split("[")[0]
        st = states.get(key) or states.get(base + "[0]")
        if st is None and not any(n.startswith(base + "[") for n in states):
            errs.add(f"block {name!r} has no internal state {key!r}", rinit.line_of(key),
                     f"{field0}.initial.{key}")
            continue
        unit = (st or next(s for n, s in states.items() if n.startswith(base + "["))).unit
        try:
            initial[key] = to_si(v, unit)
        except ValueError as exc:
            errs.add(str(exc), rinit.line_of(key), f"{field0}.initial.{key}")
    return BlockSpec(name, cls, values, connect, inputs, initial, line, constants)


def _parse_section(raw, fields, errs, section, file_line):
    out = {}
    raw = raw or {}
    if not isinstance(raw, dict):
        errs.add(f"'{section}' must be a mapping", file_line, section)
        return {k: v[1] for k, v in fields.items()}
    choices = SOLVER_CHOICES if section == "solver" else {}
    for key in raw:
        if section == "solver" and key in REMOVED_SOLVER:
            errs.add(REMOVED_SOLVER[key], raw.line_of(key) if isinstance(raw, LineDict)
                     else None, f"solver.{key}")
        elif key not in fields and key not in choices:
            errs.add(f"unknown {section} setting {key!r}{_suggest(key, list(fields))}",
                     raw.line_of(key) if isinstance(raw, LineDict) else None, f"{section}.{key}")
    for key, (unit, default, low, low_open) in fields.items():
        if key not in raw or raw[key] is None:
            out[key] = default
            continue
        line = raw.line_of(key) if isinstance(raw, LineDict) else None
        try:
            v = to_si(raw[key], unit)
        except UnitMismatch as exc:
            errs.add(f"unit mismatch: {exc}", line, f"{section}.{key}")
            continue
        except ValueError as exc:
            errs.add(str(exc), line, f"{section}.{key}")
            continue
        if (low_open and not v > low) or (not low_open and not v >= low):
            errs.add(f"value {raw[key]!r} must be {'>' if low_open else '>='} {low:g} {unit}",
                     line, f"{section}.{key}")
            continue
        high = UPPER_BOUNDS.get(f"{section}.{key}")
        if high is not None and not v <= high:
            shown = "" if unit == "1" else f" {unit}"
            errs.add(f"value {raw[key]!r} must be <= {high:g}{shown}", line,
                     f"{section}.{key}")
            continue
        out[key] = v
    for key, (allowed, default) in choices.items():
        value = raw.get(key, default)
        value = default if value is None else value
        if isinstance(value, bool) and key == "peaks":
            value = "on" if value else "off"  # YAML reads on/off as booleans
        if value not in allowed:
            errs.add(f"unknown {key} {value!r}; one of {', '.join(allowed)}",
                     raw.line_of(key) if isinstance(raw, LineDict) else None,
                     f"solver.{key}")
            value = default
        out[key] = value
    if section == "solver":
        method = out["method"]
        if method == "rk4" and out.get("step") is None:
            errs.add("method rk4 needs a fixed step (solver.step)",
                     raw.line_of("method") if isinstance(raw, LineDict) else None,
                     "solver.step")
        for key in ("chunk", "max_events"):  # absent: refused above, the default stands in
            out[key] = int(out.get(key, fields[key][1]))
    return out


#: initial speeds have typical ranges as block parameters do (core/plausible.py): 20,000 rpm,
#: an electric drive's rotor; 100 m/s (360 km/h)
INITIAL_SPEED = {
    "rotational": Param("omega", "rad/s", "an initial speed of a rotational body",
                        typical=(-2100.0, 2100.0)),
    "translational": Param("v", "m/s", "an initial speed of a translational body",
                           typical=(-100.0, 100.0)),
}


def _check_initial_speed(kind, value, given, errs, line, field):
    """Warn (errs.warn) if an initial speed lies outside its typical range."""
    message = plausible.outside(field, INITIAL_SPEED[kind], value, given)
    if message:
        errs.warn(message, line, field)


def _parse_initial(raw, bodies, blocks, errs, file_line=None):
    out = {}
    if raw is None:
        return out
    if not isinstance(raw, dict):
        errs.add("'initial' must be a mapping", file_line, "initial")
        return out
    for key, entry in raw.items():
        line = raw.line_of(key) if isinstance(raw, LineDict) else None
        if key == "steady":
            if not isinstance(entry, dict) or "body" not in entry or "omega" not in entry:
                errs.add("expected {body: NAME, omega: SPEED}", line, "initial.steady")
                continue
            if entry["body"] not in bodies:
                errs.add(f"unknown body {entry['body']!r}{_suggest(entry['body'], list(bodies))}",
                         line, "initial.steady.body")
                continue
            kind = bodies[entry["body"]].cls.kind
            try:
                unit = "m/s" if kind != "rotational" else "rad/s"
                out["steady"] = (entry["body"], to_si(entry["omega"], unit))
            except ValueError as exc:
                errs.add(str(exc), line, "initial.steady.omega")
                continue
            _check_initial_speed(kind, out["steady"][1], entry["omega"], errs,
                                 entry.line_of("omega") if isinstance(entry, LineDict) else line,
                                 "initial.steady.omega")
            continue
        if key in blocks and key not in bodies:
            continue  # internal states of a block may also be given here
        if key not in bodies:
            errs.add(f"unknown body {key!r}{_suggest(key, list(bodies))}", line, f"initial.{key}")
            continue
        if not isinstance(entry, dict):
            errs.add("expected {theta: ..., omega: ...}", line, f"initial.{key}")
            continue
        rot = bodies[key].cls.kind == "rotational"
        vals = {}
        for k2, v in entry.items():
            l2 = entry.line_of(k2) if isinstance(entry, LineDict) else line
            names = {"theta": "rad" if rot else "m", "omega": "rad/s" if rot else "m/s",
                     "x": "m", "v": "m/s"}
            if k2 not in names:
                errs.add(f"unknown initial value {k2!r} (theta, omega)", l2, f"initial.{key}.{k2}")
                continue
            try:
                vals["theta" if k2 in ("theta", "x") else "omega"] = to_si(v, names[k2])
            except ValueError as exc:
                errs.add(str(exc), l2, f"initial.{key}.{k2}")
                continue
            if k2 in ("omega", "v"):
                _check_initial_speed(bodies[key].cls.kind, vals["omega"], v, errs, l2,
                                     f"initial.{key}.{k2}")
        out[key] = vals
    return out


def load_model(path: str | os.PathLike[str] | None = None, text: str | None = None,
               overrides: Iterable[str] = (), filename: str | None = None,
               max_samples: float | None = MAX_SAMPLES, t_end: float | None = None,
               strict: bool = False) -> Model:
    """Read, check and convert a model file. Raises :class:`ModelError` on bad input.

    ``max_samples``: the most samples a run may write (None: no limit), checked with
    ``t_end`` (s) when given (the run's end instead of the file's, as ``--t-end``).
    A given value outside its parameter's typical range is in the model's ``warnings``
    (:class:`ImplausibleValue`); ``strict=True`` raises them instead."""
    with registry.LOCK:  # its plugins and block types, consistent against other threads
        model = _load_model(path, text, overrides, filename, max_samples, t_end)
    if strict and model.warnings:
        raise model.warnings[0] if len(model.warnings) == 1 else ModelErrors(model.warnings)
    return model


def _load_model(path, text, overrides, filename, max_samples, t_end):
    if text is None:
        path = Path(path)
        text = read_text(path, "model")
    file = filename or (str(path) if path is not None else "<model>")
    base_dir = Path(path).parent if path is not None else Path.cwd()
    data = load_text(text, file)
    if not isinstance(data, dict):
        raise ModelError("a model file must be a mapping with a 'blocks' section", file, 1)
    errs = _Errors(file)
    for key in data:
        if key not in TOP_KEYS:
            errs.add(f"unknown top-level key {key!r}{_suggest(key, TOP_KEYS)}", data.line_of(key),
                     key)
    if data.get("rattle", 1) != 1:
        errs.add(f"unsupported format version {data.get('rattle')!r} (this is version 1)",
                 data.line_of("rattle"), "rattle")
    plugins = data.get("plugins") or []
    if not isinstance(plugins, list):
        errs.add("'plugins' must be a list", data.line_of("plugins"), "plugins")
        plugins = []
    registry.forget_plugins()  # this model's plugins only, not an earlier model's
    loaded = []
    for i, spec in enumerate(plugins):
        line = plugins.line_of(i) if hasattr(plugins, "line_of") else None
        try:
            found = registry.load_plugin(str(spec), base_dir, file, line, f"plugins[{i}]")
            loaded.append((str(spec), *registry.source_of(found[0])))
        except ModelError as exc:
            errs.items.append(exc)
    if not isinstance(data.get("parameters") or {}, dict):
        errs.add("'parameters' must be a mapping of names to values, e.g. {gear: 1}",
                 data.line_of("parameters"), "parameters")
        data["parameters"] = LineDict()
    name = data.get("name")
    if name is not None and not isinstance(name, (str, int, float)) or isinstance(name, bool):
        errs.add("'name' must be text", data.line_of("name"), "name")
        data["name"] = None
    applied = _apply_overrides(data, overrides, errs)
    parameters = dict(data.get("parameters") or {})
    raw_params = data.get("parameters") or {}
    for key, value in list(parameters.items()):
        if value is None:  # "$key" would silently drop the value it stands for
            errs.add("a model parameter needs a value (null given)",
                     raw_params.line_of(key) if isinstance(raw_params, LineDict) else None,
                     f"parameters.{key}")
            del parameters[key]
    errs.parameter_lines = {k: raw_params.line_of(k) for k in raw_params} \
        if isinstance(raw_params, LineDict) else {}
    raw_blocks = data.get("blocks")
    if not isinstance(raw_blocks, dict) or not raw_blocks:
        errs.add("the model has no 'blocks' section", data.line_of("blocks"), "blocks")
        errs.raise_if_any()
    blocks = {}
    for name, raw in raw_blocks.items():
        if not isinstance(name, str) or not _NAME.match(name):
            errs.add(f"block name {name!r} must start with a letter or '_' and hold only "
                     f"letters, digits, '_' and '-'", raw_blocks.line_of(name),
                     f"blocks.{name}")
            continue
        spec = _parse_block(name, raw, parameters, errs, raw_blocks.line_of(name), base_dir)
        if spec is not None:
            blocks[str(name)] = spec
    bodies = {n: b for n, b in blocks.items() if issubclass(b.cls, Body)}
    # connections: bodies exist and kinds match; inputs exist
    for spec in blocks.values():
        raw = raw_blocks[spec.name]
        rconn = raw.get("connect") or {}
        for port, body in spec.connect.items():
            pl = rconn.line_of(port) if isinstance(rconn, LineDict) else spec.line
            field = f"blocks.{spec.name}.connect.{port}"
            if body not in raw_blocks:
                errs.add(f"unknown body {body!r}{_suggest(body, list(bodies))}", pl, field)
                continue
            if body not in bodies:
                if body in blocks:
                    errs.add(f"{body!r} is a {blocks[body].cls.name} block, not a body", pl, field)
                continue
            kind = next(p.kind for p in spec.cls.ports if p.name == port)
            if bodies[body].cls.kind != kind:
                errs.add(f"port {port!r} is {kind} but body {body!r} is "
                         f"{bodies[body].cls.kind}", pl, field)
        for key, (blk, out, il) in list(spec.inputs.items()):
            field = f"blocks.{spec.name}.inputs.{key}"
            if blk not in raw_blocks:
                errs.add(f"unknown block {blk!r}{_suggest(blk, list(raw_blocks))}", il, field)
                continue
            if blk not in blocks:
                continue
            outs = [o.name for o in blocks[blk].cls.outputs]
            if out not in outs:
                errs.add(f"block {blk!r} has no output {out!r}{_suggest(out, outs)}", il, field)
                continue
            sig = next(s for s in spec.cls.inputs if s.name == key)
            src = next(o for o in blocks[blk].cls.outputs if o.name == out)
            if not _same_unit(sig.unit, src.unit):
                errs.add(f"unit mismatch: input {key!r} is [{sig.unit}] but {blk}.{out} is "
                         f"[{src.unit}]", il, field)
    _check_selections(blocks, raw_blocks, data.get("parameters"), errs)
    initial = _parse_initial(data.get("initial"), bodies, blocks, errs,
                             data.line_of("initial"))
    raw_init = data.get("initial") or {}
    for name, entry in (raw_init.items() if isinstance(raw_init, dict) else []):
        if name in blocks and name not in bodies and isinstance(entry, dict):
            spec = blocks[name]
            states = {s.name: s for s in spec.cls.internal_states(spec.values)}
            for key, v in entry.items():
                if key not in states:
                    errs.add(f"block {name!r} has no internal state {key!r}",
                             entry.line_of(key) if isinstance(entry, LineDict) else None,
                             f"initial.{name}.{key}")
                    continue
                try:
                    spec.initial[key] = to_si(v, states[key].unit)
                except ValueError as exc:
                    errs.add(str(exc), None, f"initial.{name}.{key}")
    scenario = _parse_section(data.get("scenario"), SCENARIO_FIELDS, errs, "scenario",
                              data.line_of("scenario"))
    solver = _parse_section(data.get("solver"), SOLVER_FIELDS, errs, "solver",
                            data.line_of("solver"))
    raw_sc = data.get("scenario")
    sline = raw_sc.line if isinstance(raw_sc, LineDict) else data.line_of("scenario")
    tline = raw_sc.line_of("t_end") if isinstance(raw_sc, LineDict) else sline
    by_set = [errs.overridden[k] for k in ("scenario.t_end", "scenario.sample_rate",
                                            "scenario.t_start") if k in errs.overridden]
    if "t_end" not in scenario or "t_start" not in scenario or "sample_rate" not in scenario:
        pass  # reported above
    elif not (t_end if t_end is not None else scenario["t_end"]) > scenario["t_start"]:
        if t_end is None:
            errs.add(f"t_end ({scenario['t_end']:g} s) must be after t_start "
                     f"({scenario['t_start']:g} s)", tline, "scenario.t_end")
    else:
        msg = check_samples(scenario, max_samples, t_end)
        if msg and t_end is not None:
            errs.items.append(ModelError(msg, "--t-end"))
        elif msg and by_set:
            errs.items.append(ModelError(f"{msg} (from --set {', '.join(by_set)})", "--set",
                                         None, "scenario"))
        elif msg:
            errs.add(msg, tline, "scenario.t_end")
    lines = {"scenario": sline, "record": data.line_of("record"),
             "record_from": errs.overridden.get("record")}
    record = data.get("record", "all")
    if record != "all" and not isinstance(record, list):
        errs.add("'record' must be 'all' or a list of BLOCK.OUTPUT names", data.line_of("record"),
                 "record")
        record = "all"
    if isinstance(record, list):
        for i, name in enumerate(record):
            lines[f"record[{i}]"] = record.line_of(i) if hasattr(record, "line_of") else None
            if not isinstance(name, str):
                errs.add(f"expected a signal name BLOCK.OUTPUT, got {name!r}",
                         lines[f"record[{i}]"], f"record[{i}]")
            elif name in record[:i]:
                errs.add(f"{name!r} is recorded twice", lines[f"record[{i}]"], f"record[{i}]")
    errs.raise_if_any()
    return Model(file=file, text=text, name=str(data.get("name") or Path(file).stem),
                 blocks=blocks, parameters=parameters, initial=initial, scenario=scenario,
                 solver=solver, record=record, overrides=applied, lines=lines,
                 plugins=loaded, warnings=errs.warnings)


def _check_selections(blocks, raw_blocks, raw_params, errs):
    """A model-wide selection: blocks of a type with ``selects = (SELECTED, NUMBER)`` (the
    synchroniser: selected, gear_number) whose SELECTED is the same model parameter
    (``selected: $gear``) form one box, and that parameter must be the NUMBER of one of
    them, or 0 (none engaged): ``--set gear=7`` on a five-speed box is refused, on the
    parameter (or its --set), naming the gears it has. A literal SELECTED concerns its
    block alone (a model of one pair of a larger box) and is left as it is."""
    boxes = {}  # (type, parameter name) -> (numbers, selected value)
    for spec in blocks.values():
        sel = getattr(spec.cls, "selects", None)
        raw = raw_blocks[spec.name].get(sel[0]) if sel else None
        if not (isinstance(raw, str) and raw.startswith("$")) or \
                spec.values.get(sel[0]) is None:
            continue
        numbers, _ = boxes.setdefault((spec.cls, raw[1:]), (set(), int(spec.values[sel[0]])))
        if spec.values.get(sel[1]) is not None:
            numbers.add(int(spec.values[sel[1]]))
    for (cls, key), (numbers, value) in boxes.items():
        if value == 0 or value in numbers:
            continue
        line = raw_params.line_of(key) if isinstance(raw_params, LineDict) else None
        listed = ", ".join(str(n) for n in sorted(numbers)) or "none"
        errs.add(f"{value} selects no {cls.name}: their {cls.selects[1]}s are {listed} (0 "
                 f"selects none)", line, f"parameters.{key}")


def _same_unit(a, b):
    if a == b or a in ("", "1") and b in ("", "1"):
        return True
    try:
        from .units import registry as ureg

        u = ureg()
        return u.Quantity(1, a or "dimensionless").is_compatible_with(b or "dimensionless")
    except Exception:
        return False
