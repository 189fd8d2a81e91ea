"""Writing output files safely: never over an input, never half-written, never left behind.

A file is written to a temporary name beside its destination, flushed to disk and renamed over the
destination, so a reader sees the old file or the new one, never a mixture, and an output never
appears empty. A destination that is a symbolic link is written through (the link's target is
replaced, the link stays); folders, devices and other special files are refused.

A write the system refuses (a full disk, a quota, an I/O error, a read-only file system) is an
:class:`~ironcal.errors.OutputError` that says what was kept (:func:`write_error`, the one place that
words them). Temporary files are removed on every exit Python sees: an exception, Ctrl-C (and SIGTERM
or SIGHUP, which the command line turns into Ctrl-C), and interpreter exit (:mod:`atexit`) for any
still pending; only a SIGKILL or a power cut can leave one, under a hidden name that blocks nothing.
"""

import atexit
import errno
import os
import shutil
import signal
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from ironcal.errors import InputError, OutputError

#: What each refusal of a write means for a person, and what to do about it.
_WRITE_FAULTS = {
    errno.ENOSPC: ("the disk is full", "free some space, or write to another disk"),
    errno.EDQUOT: ("the disk quota is exceeded", "free some space, or write to another disk"),
    errno.EFBIG: ("the file is larger than this file system allows", "write to another disk"),
    errno.EIO: ("the disk reported an input/output error", "check the disk (dmesg), or write to another one"),
    errno.EROFS: ("the file system is read-only", "write to another folder"),
    errno.EACCES: ("permission denied", "write to a folder you may write to"),
    errno.EPERM: ("permission denied", "write to a folder you may write to"),
}


def write_error(exc: OSError, where: str | os.PathLike, kept: str) -> OutputError:
    """The error of a write the system refused (``exc``), naming ``where`` and saying what was ``kept``
    (``"nothing was written"``, ``"the 120 samples before are saved"``)."""
    fault = _WRITE_FAULTS.get(exc.errno) if exc.errno is not None else None
    what, hint = fault if fault is not None else (f"cannot write: {exc.strerror or exc}", None)
    return OutputError(f"{what}; {kept}", where=str(where), hint=hint)


def check_output_path(path: str | os.PathLike, *, force: bool, inputs: tuple = ()) -> Path:
    """Return ``path`` as a Path after refusing the outputs that would lose data.

    Refuses an empty name, a folder or special file, an output that is one of ``inputs`` (always),
    an existing file (unless ``force``) and a missing folder.
    """
    if not str(path):
        raise InputError("the output file name is empty", hint="give a file name after -o")
    out = Path(path)
    target = Path(os.path.realpath(out))
    if target.exists():
        mode = target.stat().st_mode
        if stat.S_ISDIR(mode):
            raise InputError(
                "is a folder; the output must be a file", where=str(out), hint="give a file name inside the folder"
            )
        if not stat.S_ISREG(mode):
            raise InputError("is not a regular file (a device or a pipe?); ironcal writes only files", where=str(out))
        for src in inputs:
            if src is not None and Path(src).exists() and os.path.samefile(target, src):
                raise InputError(
                    "the output would overwrite an input file",
                    where=str(out),
                    hint="choose another output name; ironcal never overwrites its input",
                )
        if not force:
            raise InputError(
                "output file already exists", where=str(out), hint="pass --force to replace it, or choose another name"
            )
    if not target.parent.is_dir():
        raise InputError("the output folder does not exist", where=str(out.parent))
    return out


# ---------------------------------------------------------------- temporary files, removed on every exit

#: Temporary files and folders of writes in progress: removed at interpreter exit if still there.
_PENDING: set[Path] = set()
_DEFERRED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP back while the block runs (a temporary is made and registered, a
    name is published): an interrupt then comes after it, never between two steps that belong together."""
    try:
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, _DEFERRED)
    except (AttributeError, OSError, ValueError):  # no POSIX signal masks here
        yield
        return
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def temporary_file(dest: Path, suffix: str = ".tmp") -> tuple[int, Path]:
    """A new hidden file beside ``dest`` (``.NAME.XXXX.tmp``), registered for removal: (descriptor, path).
    The caller publishes it with :func:`os.replace` and then calls :func:`release`."""
    with signals_deferred():
        fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=suffix, dir=dest.parent)
        _PENDING.add(Path(tmp))
    return fd, Path(tmp)


def temporary_folder(dest: Path, suffix: str = ".tmp") -> Path:
    """A new hidden folder beside ``dest``, registered for removal (see :func:`temporary_file`)."""
    with signals_deferred():
        tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=suffix, dir=dest.parent))
        _PENDING.add(tmp)
    return tmp


def release(tmp: Path) -> None:
    """Forget ``tmp`` (published or removed)."""
    _PENDING.discard(tmp)


def remove(tmp: Path) -> None:
    """Remove the temporary ``tmp`` (a file or a folder) if it is still there, and forget it."""
    if tmp.is_dir() and not tmp.is_symlink():
        shutil.rmtree(tmp, ignore_errors=True)
    else:
        tmp.unlink(missing_ok=True)
    release(tmp)


@atexit.register
def _remove_pending() -> None:
    for tmp in list(_PENDING):
        remove(tmp)


def sync_folder(path: str | os.PathLike) -> None:
    """fsync the folder ``path``, so that a name just given in it (a rename, a link) survives a power cut
    as its file's data does. A file system that cannot sync a folder is left as it is."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # EINVAL: not supported here
        pass
    finally:
        os.close(fd)


def new_file_mode(dest: Path) -> int:
    """The permissions of a file written at ``dest``: the old file's, or the usual ones (0666 less the umask)."""
    return stat.S_IMODE(dest.stat().st_mode) if dest.exists() else 0o666 & ~_umask()


@contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", *, sync_name: bool = True) -> Iterator[IO]:
    """Open a temporary file beside ``path``; on success fsync it, rename it to ``path`` and fsync the folder
    (about 10 ms on an ext4 disk; ``sync_name`` False leaves that to the caller, who writes many files and
    calls :func:`sync_folder` once).

    The new file gets the old file's permissions, or the usual ones (0666 less the umask). A write the
    system refuses is an :class:`OutputError` naming the path (the old file is then unchanged and the
    temporary removed); any other exception removes the temporary too.
    """
    dest = Path(os.path.realpath(path))
    kept = f"an existing {Path(path).name} is unchanged" if dest.exists() else "nothing was written"
    try:
        fd, tmp = temporary_file(dest)
    except OSError as exc:
        raise write_error(exc, path, kept) from None
    try:
        os.fchmod(fd, new_file_mode(dest))
        with os.fdopen(fd, mode, encoding=None if "b" in mode else "utf-8", newline=None if "b" in mode else "") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        with signals_deferred():
            os.replace(tmp, dest)
            release(tmp)
        if sync_name:
            sync_folder(dest.parent)
    except OSError as exc:
        remove(tmp)
        raise write_error(exc, path, kept) from None
    except BaseException:
        remove(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
