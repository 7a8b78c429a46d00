"""Writing files so that a failed or interrupted write never destroys an earlier file.

Every file the package writes goes first to a temporary file beside its destination (same
folder, so the same file system), is flushed to disk, and is then renamed over the
destination (`os.replace`, atomic on POSIX and Windows). A write that fails or is interrupted
(a full disk, SIGINT, an exception of the code producing the content) removes its temporary
file and leaves the earlier file as it was. An `OSError` raised while writing names the
destination, not the temporary file.

A folder is replaced the same way (`atomic_dir`): built beside, then swapped in; an
interruption leaves either the earlier folder or the new complete one.

Examples
--------
>>> import pathlib, tempfile
>>> from prm_sync import fileio
>>> out = pathlib.Path(tempfile.mkdtemp()) / "a.txt"
>>> fileio.write_text(out, "first")
>>> try:
...     with fileio.atomic_open(out) as f:
...         _ = f.write("half of the sec")
...         raise RuntimeError("interrupted")
... except RuntimeError:
...     pass
>>> out.read_text()
'first'
"""

from __future__ import annotations

import contextlib
import glob
import os
import secrets
import shutil
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

#: Temporary files and folders start with this (beside their destination); a leftover of a
#: killed process (SIGKILL, power loss) can be removed by hand and is never read.
TEMP_PREFIX = ".prm-tmp-"


def temp_path(path: str | os.PathLike[str]) -> Path:
    """A fresh temporary name beside `path`, keeping its suffix (numpy and matplotlib read
    the format from it).

    Parameters
    ----------
    path : path-like
        The destination.

    Returns
    -------
    Path
        ``DIR/.prm-tmp-<random>-NAME``: hidden, unique, in the destination's folder.

    Examples
    --------
    >>> from prm_sync.fileio import temp_path
    >>> p = temp_path("results/smc.npz")
    >>> p.parent.name, p.name.startswith(".prm-tmp-"), p.suffix
    ('results', True, '.npz')
    """
    path = Path(path)
    return path.with_name(f"{TEMP_PREFIX}{secrets.token_hex(6)}-{path.name}")


def _fsync_dir(folder: Path) -> None:
    if os.name != "posix":
        return
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _named(exc: OSError, tmp: Path, path: Path) -> OSError:
    """The same error, naming the destination instead of the temporary file (or a file inside
    a temporary folder: the same file inside the destination folder).

    An error without a file name (a write on a full disk) is about the destination too. A copy
    names both files (``shutil`` puts the source first, the destination second: a full disk
    during a copy named the source); the destination wins. An error naming only another file
    (a source that cannot be read) is left as it is.
    """
    if exc.errno is None:
        return exc

    def ours(name: object) -> Path | None:
        if name is None:
            return None
        p = Path(os.fsdecode(name)) if isinstance(name, (str, bytes, os.PathLike)) else None
        if p is None:
            return None
        if p == tmp:
            return path
        try:
            return path / p.relative_to(tmp)
        except ValueError:
            return None

    where = ours(exc.filename2) or ours(exc.filename)
    if where is None:
        if exc.filename is not None:
            return exc  # about another file
        where = path
    return type(exc)(exc.errno, exc.strerror, str(where))


def _keep_mode(path: Path, tmp: Path) -> None:
    """Give the new file the permission bits of the one it replaces (writing in place kept
    them; a new file gets the umask's)."""
    try:
        mode = stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        return  # no earlier file
    os.chmod(tmp, mode)


def _present(path: Path) -> bool:
    return path.exists() or path.is_symlink()


def _suffixed(tmp: Path) -> list[Path]:
    """Files a writer made by adding a suffix to the temporary name (np.savez adds ``.npz``,
    savefig the format's); the random name makes them ours."""
    try:
        return sorted(tmp.parent.glob(glob.escape(tmp.name) + "?*"))
    except OSError:
        return []


def _nothing_written(tmp: Path) -> str:
    extra = _suffixed(tmp)
    if extra:
        added = extra[0].name[len(tmp.name):]
        return (f"the writer wrote nothing there (it added {added!r} to the name: give a name "
                "that ends with it)")
    return "the writer wrote nothing"


def _remove(tmp: Path, also_suffixed: bool = False) -> None:
    for p in [tmp, *(_suffixed(tmp) if also_suffixed else [])]:
        with contextlib.suppress(OSError):
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()


def npz_path(path: str | os.PathLike[str]) -> Path:
    """The file `np.savez` writes for `path`: ``.npz`` added to a name not ending with it.

    Writers give this name to `atomic_path`, whose temporary file keeps the
    suffix, so that numpy adds nothing to the temporary name.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    Path

    Examples
    --------
    >>> from prm_sync.fileio import npz_path
    >>> npz_path("runs/smc").name, npz_path("runs/smc.npz").name, npz_path("a.dat").name
    ('smc.npz', 'smc.npz', 'a.dat.npz')
    """
    text = os.fspath(path)
    return Path(text if text.endswith(".npz") else text + ".npz")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path to write; renamed over `path` when the block ends without error.

    For writers that take a file name (``np.savez``, ``Figure.savefig``, ``sqlite3``). If the
    block raises (anything, KeyboardInterrupt too) the temporary file is removed and `path` is
    left as it was.

    Parameters
    ----------
    path : path-like
        The destination. Its folder must exist.

    Yields
    ------
    Path
        Where to write (same folder and suffix as `path`).

    Raises
    ------
    OSError
        If the write or the rename fails; it names `path`.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import numpy as np
    >>> from prm_sync.fileio import atomic_path
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "x.npz"
    >>> with atomic_path(out) as tmp:
    ...     np.savez(tmp, x=np.arange(3))
    >>> np.load(out)["x"].tolist()
    [0, 1, 2]
    """
    path = Path(path)
    named = path
    if path.is_symlink():  # write through the link, as open(path, "w") did
        path = Path(os.path.realpath(path))
    tmp = temp_path(path)
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(2, _nothing_written(tmp), str(named))
        if tmp.is_file():
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
            _keep_mode(path, tmp)
        os.replace(tmp, path)
    except OSError as exc:
        _remove(tmp, also_suffixed=True)
        raise _named(exc, tmp, named) from exc
    except BaseException:
        _remove(tmp, also_suffixed=True)
        raise
    _fsync_dir(path.parent)


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w", **kwargs: Any) -> Iterator[IO[Any]]:
    """`open` for writing, into a temporary file renamed over `path` when the block ends.

    Parameters
    ----------
    path : path-like
        The destination.
    mode : {"w", "wb", "x", "xb"}
        Text or binary; "x" refuses an existing destination (checked when the block ends).
    **kwargs
        Passed to `open` (``encoding``, ``newline``, ...); text mode defaults to UTF-8.

    Yields
    ------
    file object

    Raises
    ------
    ValueError
        For a mode that does not write a whole file.
    FileExistsError
        Mode "x" and `path` exists.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.fileio import atomic_open
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "a.csv"
    >>> with atomic_open(out, newline="") as f:
    ...     _ = f.write("t,e\\n")
    >>> out.read_text()
    't,e\\n'
    """
    if mode not in ("w", "wb", "x", "xb"):
        raise ValueError(f"atomic_open: mode {mode!r} (expected 'w', 'wb', 'x' or 'xb')")
    if "b" not in mode:
        kwargs.setdefault("encoding", "utf-8")
    path = Path(path)
    with atomic_path(path) as tmp:
        with open(tmp, "xb" if "b" in mode else "x", **kwargs) as f:
            yield f
            f.flush()
        if mode.startswith("x") and path.exists():
            raise FileExistsError(17, "File exists", str(path))


def write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> None:
    """Write `text` to `path` atomically (`atomic_open`).

    Parameters
    ----------
    path : path-like
    text : str
    encoding : str, optional

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.fileio import write_text
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "a.txt"
    >>> write_text(out, "done")
    >>> out.read_text()
    'done'
    """
    with atomic_open(path, "w", encoding=encoding, newline="") as f:
        f.write(text)


def write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write `data` to `path` atomically (`atomic_open`).

    Parameters
    ----------
    path : path-like
    data : bytes

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.fileio import write_bytes
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "a.bin"
    >>> write_bytes(out, b"\\x00\\x01")
    >>> out.read_bytes()
    b'\\x00\\x01'
    """
    with atomic_open(path, "wb") as f:
        f.write(data)


def copy_file(source: str | os.PathLike[str], path: str | os.PathLike[str]) -> None:
    """Copy the contents of `source` to `path` atomically (`atomic_open`).

    Unlike `shutil.copyfile`, a failed write (a full disk) names the destination, not the
    source, and leaves an earlier `path` as it was. An error reading `source` names `source`.

    Parameters
    ----------
    source : path-like
        The file to copy.
    path : path-like
        The destination.

    Raises
    ------
    OSError
        Naming `source` if it cannot be read, `path` if it cannot be written.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.fileio import copy_file, write_text
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> write_text(folder / "a.c", "int x;\\n")
    >>> copy_file(folder / "a.c", folder / "b.c")
    >>> (folder / "b.c").read_text()
    'int x;\\n'
    """
    with open(source, "rb") as src, atomic_open(path, "wb") as dst:
        while True:
            try:
                chunk = src.read(1 << 20)
            except OSError as exc:  # a read error names the source, not the destination
                raise type(exc)(exc.errno, exc.strerror, os.fspath(source)) from exc
            if not chunk:
                break
            dst.write(chunk)


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary folder to fill; swapped in for `path` when the block ends without error.

    An earlier folder at `path` is moved aside, the new one renamed into place, and the earlier
    one removed; an interruption at any point leaves either the earlier folder or the new
    complete one at `path` (and at worst a hidden ``.prm-tmp-`` folder beside it).

    Parameters
    ----------
    path : path-like
        The destination folder. Its parent must exist.

    Yields
    ------
    Path
        The folder to fill (empty, beside `path`).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.fileio import atomic_dir
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "kit"
    >>> with atomic_dir(out) as tmp:
    ...     _ = (tmp / "main.c").write_text("int main(void) { return 0; }\\n")
    >>> sorted(p.name for p in out.iterdir())
    ['main.c']
    """
    path = Path(path)
    tmp = temp_path(path)
    try:
        tmp.mkdir()
        yield tmp
        old = temp_path(path) if path.exists() or path.is_symlink() else None
        try:
            if old is not None:
                os.replace(path, old)
            os.replace(tmp, path)
        except BaseException:
            # judged by what is on disk: also right for an interrupt between the two renames
            if old is not None and _present(old) and not _present(path):
                os.replace(old, path)
            raise
        if old is not None:
            _remove(old)
    except OSError as exc:
        _remove(tmp)
        raise _named(exc, tmp, path) from exc
    except BaseException:
        _remove(tmp)
        raise
    _fsync_dir(path.parent)
