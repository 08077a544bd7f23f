"""Atomic file writes: write to a temporary name in the same folder, then rename into place."""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from typing import Callable


def _umask() -> int:
    # Linux reports the umask without changing it; os.umask(0) would, for a moment, for every thread.
    try:
        with open("/proc/self/status", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o077)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], None]) -> None:
    """Call `write(name)` so that `path` ends up with the new content or keeps the old one.

    What happens depends on what `path` names:

    - a regular file, or nothing yet: `write` fills a temporary file (``.tmp-*``) in the same
      folder, which is then renamed onto `path`. An interrupted or failed write leaves the old
      file and removes the temporary. An existing file keeps its permission bits (and, where the
      caller may set them, its owner and group); a new one gets what open() gives, 0o666 & ~umask.
      The rename makes a new inode, so other hard links to the old file keep the old content.
    - a symbolic link (to any depth): it is followed and stays a link; its final target is
      replaced as above, with the temporary in the target's folder. A dangling link creates its
      target, as shell redirection does.
    - something that is not a regular file (a FIFO, a character or block device, ...): `write`
      is called on `path` itself, with no temporary and no rename, as `cp` and shell redirection
      do; that write is not atomic. Errors are not swallowed: a full device (/dev/full) raises
      OSError (ENOSPC) and the node is left as it was.
    - a directory: IsADirectoryError; a path that ends with a separator ("newdir/") names a
      folder, not a file: ValueError (it would have written a file named "newdir").

    Any other problem (no permission, a symlink loop, a missing folder) raises its OSError.
    """
    path = os.fspath(path)
    if path.endswith(os.sep) or (os.altsep and path.endswith(os.altsep)):
        if os.path.isdir(path):
            raise IsADirectoryError(errno.EISDIR, "Is a directory", path)
        raise ValueError(f"path {path!r} ends with {path[-1]!r}: it names a folder, give a file name in it "
                         f"(e.g. {os.path.join(path, 'result.npz')!r})")
    try:
        st = os.stat(path)  # follows symlinks
    except FileNotFoundError:
        st = None  # nothing there, or a dangling link: create (the link's target)
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), path)
    if st is not None and not stat.S_ISREG(st.st_mode):
        write(path)  # FIFO, device, ...: write through, as cp and shells do
        return
    target = os.path.realpath(path)
    folder = os.path.dirname(target)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=os.path.splitext(target)[1], dir=folder)
    os.close(fd)
    try:
        write(tmp)
        # Permissions last, so that a read-only original does not stop `write` opening the file.
        if st is None:
            os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600
        else:
            mine = os.stat(tmp)
            if (st.st_uid, st.st_gid) != (mine.st_uid, mine.st_gid):
                try:
                    os.chown(tmp, st.st_uid, st.st_gid)
                except PermissionError:
                    pass  # only root (or the owner, for the group) may; the bits still carry over
            os.chmod(tmp, stat.S_IMODE(st.st_mode))
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write `text` (UTF-8) to `path` with `atomic_write`."""

    def write(name: str) -> None:
        with open(name, "w", encoding="utf-8") as fh:
            fh.write(text)

    atomic_write(path, write)


def lock_folder(path: str) -> int | None:
    """An exclusive lock on the folder `path` itself (flock on the folder, no file added), held by
    the returned descriptor until it is closed (or the process ends); None when another open
    description holds it (another process, or another call in this one). On a file system that
    does not support flock the descriptor is returned unlocked: the lock is a safeguard, not a
    requirement."""
    import fcntl

    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    except OSError as exc:  # a file system without flock (some network ones): no lock, as before
        if exc.errno not in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EINVAL):
            os.close(fd)
            raise
    return fd
