"""Where results are written: default names, checks before a run, one writer per file.

A result (``rattle run``) or an archive (``rattle sweep``) is written as ``OUT.part`` and
renamed to ``OUT`` when complete. This module decides ``OUT`` and guards it:

- :func:`default_output` builds the default name from the model's or study's ``name:``, in
  the working directory and nowhere else (``name: ../x`` gives ``./x.h5``, never ``../x.h5``).
- :func:`check_output` fails at once (a :class:`ModelError`, exit code 2) for an output that
  cannot be written, before anything is compiled or run.
- :class:`OutputLock` holds ``OUT.lock`` (an advisory ``flock`` with the owner's pid in it)
  for the whole run: a second process writing the same ``OUT`` is refused and told which
  process writes it. The lock is released by the kernel when a process dies, so a stale lock
  file of a crashed run never blocks a new run.
"""
import os
import re
import sys
from pathlib import Path

from .errors import ModelError

#: longest default file stem: leaves room for ".h5.part" and ".lock" in a 255-byte name
MAX_STEM = 120
_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]+")


def safe_stem(name, fallback="rattle"):
    """A file stem from a model or study name: letters, digits, ``._+-``; no path."""
    stem = _UNSAFE.sub("_", str(name)).strip("._") or fallback
    return stem[:MAX_STEM]


def default_output(name, suffix=".h5"):
    """``./STEM.h5`` in the working directory, from a ``name:`` that may hold anything."""
    return Path(safe_stem(name) + suffix)


def _name_max(folder):
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def check_output(out, option="-o"):
    """Fail now (exit 2) if ``out`` and its ``.part`` cannot be written.

    Checks: not a folder, its folder exists and is writable, the file name (with ``.part``
    and ``.lock``) fits the file system, an existing ``out`` is a regular file.
    """
    out = Path(out)
    where = str(out)
    folder = out.parent if str(out.parent) else Path(".")
    try:
        if not folder.exists():
            raise ModelError(f"the folder {str(folder)!r} does not exist", option)
        if not folder.is_dir():
            raise ModelError(f"{str(folder)!r} is not a folder", option)
        limit = _name_max(folder)
        if len(os.fsencode(out.name + ".part")) > limit:
            raise ModelError(f"the file name {out.name[:40]!r}... is too long for the file "
                             f"system ({len(os.fsencode(out.name))} bytes; at most "
                             f"{limit - 5} with '.part')", option)
        if out.is_dir():
            raise ModelError(f"{where!r} is a folder; give a file name, e.g. "
                             f"{str(out / 'result.h5')!r}", option)
        if not os.access(folder, os.W_OK | os.X_OK):
            raise ModelError(f"the folder {str(folder)!r} is not writable", option)
        for path in (out, Path(f"{out}.part"), Path(f"{out}.lock")):
            if path.exists() and not path.is_file():
                raise ModelError(f"{str(path)!r} exists and is not a regular file", option)
        if out.exists() and not os.access(out, os.W_OK):
            raise ModelError(f"{where!r} exists and is read-only; it would not be replaced",
                             option)
    except OSError as exc:  # a path the system refuses outright (a loop of links, ...)
        raise ModelError(f"cannot use {where!r}: {exc.strerror}", option) from None
    return out


def check_output_folder(folder, option="-o"):
    """Fail now (exit 2) if the figures and pages of a report cannot go into ``folder``:
    an existing ``folder`` must be a writable folder; a new one must be creatable (its
    nearest existing parent a writable folder, each name fitting the file system)."""
    folder = Path(folder)
    where = str(folder)
    try:
        if folder.exists():
            if not folder.is_dir():
                raise ModelError(f"{where!r} exists and is not a folder; give a folder for "
                                 f"the figures and summary.md", option)
            if not os.access(folder, os.W_OK | os.X_OK):
                raise ModelError(f"the folder {where!r} is not writable", option)
            return folder
        parent = folder.absolute().parent
        while not parent.exists():
            parent = parent.parent
        if not parent.is_dir():
            raise ModelError(f"{str(parent)!r} is not a folder", option)
        if not os.access(parent, os.W_OK | os.X_OK):
            raise ModelError(f"the folder {str(parent)!r} is not writable: {where!r} cannot "
                             f"be created", option)
        limit = _name_max(parent)
        for part in folder.parts:
            if len(os.fsencode(part)) > limit:
                raise ModelError(f"the name {part[:40]!r}... is too long for the file system "
                                 f"({len(os.fsencode(part))} bytes; at most {limit})", option)
    except OSError as exc:  # a path the system refuses outright (a loop of links, ...)
        raise ModelError(f"cannot use {where!r}: {exc.strerror}", option) from None
    return folder


class OutputLock:
    """``with OutputLock(out):`` holds ``OUT.lock`` for one writer; a second is refused.

    Raises :class:`ModelError` (exit code 2) naming the process that holds the lock. On
    entry, a ``.part`` left by a crashed run is reported (it is replaced by this run).
    """

    def __init__(self, out, option="-o", say=None):
        self.out = Path(out)
        self.path = Path(f"{out}.lock")
        self.option = option
        self.say = say if say is not None else (
            lambda msg: print(f"rattle: {msg}", file=sys.stderr))
        self.fd = None

    def __enter__(self):
        import fcntl

        for _ in range(10):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise ModelError(f"cannot create the lock file {str(self.path)!r}: "
                                 f"{exc.strerror}", self.option) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                owner = os.read(fd, 64).decode("ascii", "replace").strip() or "?"
                os.close(fd)
                raise ModelError(f"another rattle process (pid {owner}) is writing "
                                 f"{str(self.out)!r}; wait for it, or choose another output",
                                 self.option) from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # its owner removed the file between our open and flock: again
        else:  # pragma: no cover
            raise ModelError(f"cannot take the lock {str(self.path)!r}", self.option)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self.fd = fd
        return self

    def stale_part(self):
        """The ``.part`` of an earlier run that ended without renaming it, or None."""
        part = Path(f"{self.out}.part")
        return part if part.exists() else None

    def __exit__(self, *exc):
        if self.fd is not None:
            try:
                os.unlink(self.path)  # while still held: no one can take a dead file's lock
            except OSError:
                pass
            os.close(self.fd)
            self.fd = None
        return False
