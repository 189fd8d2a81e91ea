"""A small disk for the disk-full tests: a real 64 KB tmpfs when the test may mount one (CI runs as root),
else a folder whose writes fail with ENOSPC beyond 64 KB (injected at the write calls ironcal makes).

``disk.fill(leave)`` leaves ``leave`` bytes free; ``disk.read_only()`` makes the file system read-only.
Set ``IRONCAL_TEST_NO_TMPFS=1`` to use the injected disk where a tmpfs could be mounted.
"""

import builtins
import errno
import os
import subprocess
from pathlib import Path

SIZE = 64 * 1024


class SmallDisk:
    """``path``: the folder on the small disk; ``real``: a tmpfs (else the writes are counted and refused)."""

    def __init__(self, path: Path, real: bool, monkeypatch=None):
        self.path, self.real, self._monkeypatch = path, real, monkeypatch
        self._used = 0
        self._readonly = False
        if not real:
            self._inject()

    def free(self) -> int:
        if self.real:
            st = os.statvfs(self.path)
            return st.f_bavail * st.f_frsize
        return SIZE - self._used

    def fill(self, leave: int = 0) -> None:
        """Fill the disk but ``leave`` bytes (rounded to the file system's pages)."""
        filler = self.path / "filler"
        size = max(0, self.free() - leave)
        if self.real:
            with open(filler, "wb") as f:
                f.write(b"\0" * size)
        else:
            filler.write_bytes(b"")
            self._used += size

    def read_only(self) -> None:
        if self.real:
            subprocess.run(["mount", "-o", "remount,ro", str(self.path)], check=True)
        self._readonly = True

    def leftovers(self) -> list[str]:
        """Files on the disk but the filler: temporaries that were not removed, outputs that were."""
        return sorted(p.name for p in self.path.iterdir() if p.name != "filler")

    # ------------------------------------------------------------ injected: without a tmpfs

    def _on_disk(self, fd: int) -> bool:
        try:
            return Path(os.readlink(f"/proc/self/fd/{fd}")).is_relative_to(self.path)
        except OSError:
            return False

    def _spend(self, n: int) -> int:
        if self._readonly:
            raise OSError(errno.EROFS, os.strerror(errno.EROFS))
        room = SIZE - self._used
        if room <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = min(n, room)
        self._used += n
        return n

    def _inject(self) -> None:
        mp, disk = self._monkeypatch, self
        real_write, real_fdopen, real_open, real_mkstemp = os.write, os.fdopen, builtins.open, None
        import tempfile

        real_mkstemp, real_mkdtemp = tempfile.mkstemp, tempfile.mkdtemp

        def write(fd, data):
            if disk._on_disk(fd):
                return real_write(fd, bytes(data)[: disk._spend(len(data))])
            return real_write(fd, data)

        class Counted:
            def __init__(self, f):
                self._f = f

            def write(self, data):
                if disk._on_disk(self._f.fileno()):
                    size = len(data.encode() if isinstance(data, str) else data)
                    if disk._spend(size) < size:
                        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                return self._f.write(data)

            def __getattr__(self, name):
                return getattr(self._f, name)

            def __enter__(self):
                self._f.__enter__()
                return self

            def __exit__(self, *exc):
                return self._f.__exit__(*exc)

            def __iter__(self):
                return iter(self._f)

        def fdopen(fd, *a, **k):
            return Counted(real_fdopen(fd, *a, **k))

        def opener(file, mode="r", *a, **k):
            f = real_open(file, mode, *a, **k)
            return Counted(f) if any(c in mode for c in "wax+") else f

        def mkstemp(*a, **k):
            if disk._readonly and Path(k.get("dir", "")).is_relative_to(disk.path):
                raise OSError(errno.EROFS, os.strerror(errno.EROFS))
            return real_mkstemp(*a, **k)

        def mkdtemp(*a, **k):
            if disk._readonly and Path(k.get("dir", "")).is_relative_to(disk.path):
                raise OSError(errno.EROFS, os.strerror(errno.EROFS))
            return real_mkdtemp(*a, **k)

        mp.setattr(os, "write", write)
        mp.setattr(os, "fdopen", fdopen)
        mp.setattr(tempfile, "mkstemp", mkstemp)
        mp.setattr(tempfile, "mkdtemp", mkdtemp)
        import ironcal.report.output as report_output

        mp.setattr(report_output, "open", opener, raising=False)


def small_disk(tmp_path: Path, monkeypatch):
    """Yield a :class:`SmallDisk` in ``tmp_path`` (a generator for a pytest fixture)."""
    path = tmp_path / "small"
    path.mkdir()
    mounted = (
        os.geteuid() == 0
        and not os.environ.get("IRONCAL_TEST_NO_TMPFS")  # to try the injected disk where a tmpfs would do
        and subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={SIZE}", "tmpfs", str(path)], capture_output=True
        ).returncode
        == 0
    )
    try:
        yield SmallDisk(path, mounted, monkeypatch)
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(path)], capture_output=True)


def synced_folders(monkeypatch) -> list[str]:
    """The folders fsynced from now on, in order (each fsynced descriptor's path, when it is a folder)."""
    synced, real = [], os.fsync

    def fsync(fd):
        path = os.readlink(f"/proc/self/fd/{fd}")
        if os.path.isdir(path):
            synced.append(path)
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    return synced
