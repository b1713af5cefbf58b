"""Output directories that are whole or absent.

Every command that writes results (``run`` / :meth:`SimulationResult.save`, ``plot``,
``compare``, ``reproduce``) writes through :func:`staged_output`:

1. :func:`check_target` first decides whether the target may be written: it may be absent,
   an empty directory, or a *complete fxtquad output* (a directory whose ``manifest.json``
   verifies, see below), which is then replaced whole. Any other non-empty directory (a
   user's files) is refused with one line unless ``force=True`` (``--force``), which replaces
   it whole too. Old and new files are never merged.
2. Everything is written into a temporary sibling ``.NAME.fxtquad-tmp-PID-RANDOM``.
3. When every file is written, ``manifest.json`` is added (fxtquad version, command,
   scenario hash, every file with its size and sha256, ``complete: true``), the files and
   directories are flushed to disk (fsync), and the temporary directory is moved into place:
   a plain ``rename`` when the target is absent or empty; when it holds an older output,
   Linux's ``renameat2(RENAME_EXCHANGE)`` swaps the two directories in one atomic step and
   the old one (now under the temporary name) is deleted.
4. On any error (a full disk, a bad input found late, Ctrl-C) the temporary directory is
   deleted and the target is left as it was.

Window and leftovers. A SIGKILL or power loss can leave a temporary sibling behind, never a
partial target. Where ``RENAME_EXCHANGE`` is not available (non-Linux, some network file
systems) the replacement is two renames: the old output is first renamed to
``.NAME.fxtquad-old-PID-RANDOM``, then the new one into place; between the two the target
is absent, and a kill there leaves both complete directories as siblings. The next write
to the same target (and :func:`recover`) restores such an ``-old-`` directory if the target
is missing and deletes every leftover whose process is gone; by hand, ``rm -r .NAME.fxtquad-*``
is always safe once no fxtquad process runs.

:func:`verify_output` is what ``plot`` and ``compare`` call on a run directory: the manifest
must exist, say ``complete: true``, and match the files exactly (every listed file present
with its size and sha256; no unlisted file except a nested complete output such as a run's
``figures/``, and leftovers as above).
"""

from __future__ import annotations

import ctypes
import errno
import hashlib
import json
import os
import re
import secrets
import shutil
import stat
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from .errors import InputError, check_not_cwd_or_home, check_out_dir, one_line  # noqa: F401 (re-exported)
from .validation import MAX_MANIFEST_BYTES, read_text_file

#: Name of the manifest file inside every output directory.
MANIFEST = "manifest.json"
#: Value of the manifest's ``format`` key.
FORMAT = "fxtquad-output/1"
_LEFTOVER = re.compile(r"^\.(?P<name>.*)\.fxtquad-(?P<kind>tmp|old)-(?P<pid>\d+)-[0-9a-f]+$")
_NAME_KEEP = 100  # characters of the target's name kept in a sibling's name (NAME_MAX is 255)


def sha256_text(text: str) -> str:
    """Hex sha256 of ``text`` encoded as UTF-8 (the scenario hash of a manifest)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _sha256_file(path: Path, sync: bool = False) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
        if sync:
            os.fsync(fh.fileno())
    return h.hexdigest()


def _is_leftover(name: str) -> bool:
    return _LEFTOVER.match(name) is not None


def _files(directory: Path) -> list[str]:
    """Relative paths (POSIX) of the regular files below ``directory``, manifest excluded."""
    out = []
    for root, dirs, names in os.walk(directory):
        dirs[:] = sorted(d for d in dirs if not _is_leftover(d))
        for n in sorted(names):
            rel = (Path(root) / n).relative_to(directory).as_posix()
            if rel != MANIFEST:
                out.append(rel)
    return out


def write_manifest(directory: str | Path, command: str, scenario_sha256: str | None = None,
                   extra: dict | None = None, sync: bool = True) -> dict:
    """Write ``manifest.json`` listing every file below ``directory`` and return it.

    Parameters
    ----------
    directory : str or Path
        A directory whose files are all written.
    command : str
        What wrote it, e.g. ``"fxtquad run --scenario spiral ..."``.
    scenario_sha256 : str, optional
        sha256 of the resolved scenario TOML (:func:`sha256_text`), where there is one.
    extra : dict, optional
        More JSON keys (``inputs`` of ``plot``/``compare``).
    sync : bool
        fsync every file while hashing it (so the manifest never describes unflushed data).

    Returns
    -------
    dict
        The manifest: ``format``, ``fxtquad_version``, ``command``, ``scenario_sha256``,
        ``files`` (list of ``{"path", "size" [bytes], "sha256"}``), ``complete``.
    """
    from . import __version__

    directory = Path(directory)
    files = []
    for rel in _files(directory):
        p = directory / rel
        files.append({"path": rel, "size": p.stat().st_size, "sha256": _sha256_file(p, sync)})
    manifest = {"format": FORMAT, "fxtquad_version": __version__, "command": command,
                "scenario_sha256": scenario_sha256, **(extra or {}), "files": files, "complete": True}
    path = directory / MANIFEST
    with path.open("w", encoding="utf-8") as fh:
        fh.write(json.dumps(manifest, indent=1, allow_nan=False) + "\n")
        fh.flush()
        if sync:
            os.fsync(fh.fileno())
    return manifest


def read_manifest(directory: str | Path, what: str = "output directory") -> dict:
    """The parsed ``manifest.json`` of ``directory`` (not yet checked against the files).

    Raises
    ------
    InputError
        Missing, unreadable or malformed manifest, or one without ``complete: true``.
    """
    directory = Path(directory)
    path = directory / MANIFEST
    if not path.exists():
        raise InputError(f"{what} {directory}: no {MANIFEST}, so not a complete fxtquad output "
                         "(interrupted, written by an older fxtquad, or not fxtquad's)")
    text = read_text_file(path, f"{what} {directory}", MAX_MANIFEST_BYTES)
    try:
        manifest = json.loads(text)
    except (json.JSONDecodeError, RecursionError):
        raise InputError(f"{what} {directory}: {MANIFEST} is not valid JSON") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise InputError(f"{what} {directory}: {MANIFEST} is not an fxtquad manifest ({FORMAT})")
    if manifest.get("complete") is not True:
        raise InputError(f"{what} {directory}: {MANIFEST} does not say complete: the output is incomplete")
    files = manifest.get("files")
    if not isinstance(files, list) or not all(
            isinstance(f, dict) and isinstance(f.get("path"), str) and type(f.get("size")) is int
            and isinstance(f.get("sha256"), str) for f in files):
        raise InputError(f"{what} {directory}: {MANIFEST} has a malformed file list")
    return manifest


def verify_output(directory: str | Path, what: str = "run directory") -> dict:
    """Check that ``directory`` is a complete fxtquad output whose files match its manifest.

    Parameters
    ----------
    directory : str or Path
    what : str
        How the message names the directory (``"run directory"``).

    Returns
    -------
    dict
        The manifest (see :func:`write_manifest`).

    Raises
    ------
    InputError
        One line: no manifest, an incomplete or malformed one, a listed file missing, not a
        regular file, or of another size or sha256, or a file the manifest does not list.
    """
    directory = Path(directory)
    manifest = read_manifest(directory, what)
    where = f"{what} {directory}"
    listed = set()
    for entry in manifest["files"]:
        rel = entry["path"]
        parts = Path(rel).parts
        if not parts or Path(rel).is_absolute() or ".." in parts or rel == MANIFEST:
            raise InputError(f"{where}: {MANIFEST} lists an invalid path {rel!r}")
        p = directory / rel
        try:
            st = p.lstat()
        except OSError:
            raise InputError(f"{where}: {rel} is listed in {MANIFEST} but missing") from None
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"{where}: {rel} is not a regular file")
        if st.st_size != entry["size"] or _sha256_file(p) != entry["sha256"]:
            raise InputError(f"{where}: {rel} does not match {MANIFEST} (changed since it was written)")
        listed.add(rel)
    for root, dirs, names in os.walk(directory):
        rootp = Path(root)
        keep = []
        for d in sorted(dirs):
            sub = rootp / d
            if _is_leftover(d):
                continue
            if (sub / MANIFEST).exists():  # a nested output (a run's figures/): whole on its own
                verify_output(sub, "output directory")
                continue
            keep.append(d)
        dirs[:] = keep
        for n in names:
            rel = (rootp / n).relative_to(directory).as_posix()
            if rel != MANIFEST and rel not in listed:
                raise InputError(f"{where}: {rel} is not listed in {MANIFEST} (files were added or mixed in)")
    return manifest


def is_complete_output(directory: str | Path) -> bool:
    """Whether ``directory`` holds a complete fxtquad output (see :func:`verify_output`)."""
    try:
        verify_output(directory)
    except InputError:
        return False
    return True


# ----------------------------------------------------------------- leftovers
def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True  # exists (another user's) or cannot tell: leave it
    return True


def _siblings(target: Path):
    key = target.name[:_NAME_KEEP]
    try:
        entries = list(os.scandir(target.parent))
    except OSError:
        return []
    out = []
    for e in entries:
        m = _LEFTOVER.match(e.name)
        if m and m["name"] == key:
            out.append((Path(e.path), m["kind"], int(m["pid"])))
    return out


def recover(target: str | Path) -> None:
    """Clean up after a killed writer of ``target``: restore or delete its stale siblings.

    If ``target`` is missing and a stale ``-old-`` sibling (its process is gone) holds a
    complete output, that is the previous output, interrupted while being replaced: it is
    renamed back. Every other stale ``-tmp-``/``-old-`` sibling is deleted. Siblings of a
    running process are left alone.
    """
    target = _resolved(target) if os.path.islink(target) else Path(os.path.abspath(target))
    stale = [(p, kind) for p, kind, pid in _siblings(target) if not _alive(pid)]
    if not os.path.lexists(target):
        for p, kind in stale:
            if kind == "old" and is_complete_output(p):
                try:
                    os.rename(p, target)
                except OSError:
                    pass
                break
    for p, _kind in stale:
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        elif os.path.lexists(p):  # a staged_file's temporary file
            try:
                p.unlink()
            except OSError:
                pass


def _sibling(target: Path, kind: str) -> Path:
    return target.parent / f".{target.name[:_NAME_KEEP]}.fxtquad-{kind}-{os.getpid()}-{secrets.token_hex(4)}"


# ----------------------------------------------------------------- the target rule
def _resolved(path) -> Path:
    return Path(os.path.realpath(path))


def check_output_file(target: str | Path, *, field: str = "--out", protect=()) -> Path:
    """Check that a single output file may be written (absent or a regular file, never an input).

    Parameters
    ----------
    target : str or Path
    field : str
        Names the option in messages.
    protect : iterable of path
        Files the command reads (a campaign's store): the target may not be one of them.

    Raises
    ------
    InputError
        Empty path, a directory, a device or FIFO (``/dev/full``), a protected file, or a
        parent directory that is missing or not writable.
    """
    if isinstance(target, str) and not target.strip():
        raise InputError(f"{field}: empty path (give a file name)")
    target = Path(target)
    real = _resolved(target)
    for p in protect:
        if real == _resolved(p):
            raise InputError(f"{field}: {target} is {p}, which this command reads; name another file")
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as err:
        raise InputError(f"{field}: not a usable path: {err.strerror or err}") from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise InputError(f"{field}: {target} exists and is not a regular file")
    if not real.parent.is_dir():
        raise InputError(f"{field}: {real.parent} is not a directory")
    if not os.access(real.parent, os.W_OK | os.X_OK):
        raise InputError(f"{field}: {real.parent} is not writable (the file is written beside {target} "
                         "and renamed into place)")
    return target


@contextmanager
def staged_file(target: str | Path, *, field: str = "--out", protect=()) -> Iterator[Path]:
    """Write one file whole or not at all: yield a temporary sibling, then flush and rename it.

    On any error the temporary file is deleted and ``target`` is as it was. A symbolic link
    keeps pointing where it did: the file it points to is replaced.

    Parameters
    ----------
    target, field, protect
        As :func:`check_output_file` (checked first).
    """
    target = check_output_file(target, field=field, protect=protect)
    final = _resolved(target) if os.path.islink(target) else Path(os.path.abspath(target))
    recover(final)  # temporary files of a killed earlier write
    tmp = _sibling(final, "tmp")
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, final)
        _fsync_dir(final.parent)
    finally:
        if os.path.lexists(tmp):
            os.unlink(tmp)


def check_target(target: str | Path, *, force: bool = False, field: str = "--out", protect=()) -> Path:
    """Check that ``target`` may be written (absent, empty, a complete output, or ``force``).

    Parameters
    ----------
    target : str or Path
        The output directory.
    force : bool
        Replace a non-empty directory that is not a complete fxtquad output (its files are lost).
    field : str
        Names the option in messages.
    protect : iterable of path
        Directories the command reads (``plot``'s run directory): the target may not be one
        of them or contain one.

    Returns
    -------
    Path
        ``target`` as a Path.

    Raises
    ------
    InputError
        Unusable path (see :func:`fxtquad.errors.check_out_dir`), the current or the home
        directory or one containing either (even with ``force``), a parent directory that is
        not writable, a protected directory or one containing it, or a non-empty directory
        that is not a complete fxtquad output (without ``force``).
    """
    check_out_dir(target, field)
    target = Path(target)
    real = _resolved(target)  # check_out_dir refused the current and the home directory
    parent = real.parent
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{field}: {parent} is not writable (the output is written beside {target} "
                         "and renamed into place)")
    for p in protect:
        rp = _resolved(p)
        if real == rp or real in rp.parents:
            raise InputError(f"{field}: {target} would replace {p}, which this command reads")
    recover(target)
    if target.is_dir() and not force:
        try:
            empty = not any(os.scandir(target))
        except OSError as err:
            raise InputError(f"{field}: cannot list {target}: {err.strerror or err}") from None
        if not empty and not is_complete_output(target):
            raise InputError(f"{field}: {target} is not empty and not a complete fxtquad output "
                             "(no valid manifest.json); choose another directory or pass --force to replace it")
    return target


# ----------------------------------------------------------------- publishing
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths (Linux renameat2); False where the system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EXDEV):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _publish(tmp: Path, target: Path) -> None:
    """Move the finished ``tmp`` to ``target``, replacing what is there as one step."""
    if not os.path.lexists(target):
        os.rename(tmp, target)
    elif target.is_dir() and not any(os.scandir(target)):
        os.rename(tmp, target)  # POSIX: renaming onto an empty directory replaces it
    elif _exchange(tmp, target):
        shutil.rmtree(tmp, ignore_errors=True)  # tmp now holds the old output
    else:
        aside = _sibling(target, "old")
        os.rename(target, aside)
        os.rename(tmp, target)  # window: target absent, see the module docstring
        shutil.rmtree(aside, ignore_errors=True)
    _fsync_dir(target.parent)


@contextmanager
def staged_output(target: str | Path, *, command: str, scenario_sha256: str | None = None,
                  force: bool = False, field: str = "--out", protect=(),
                  extra: dict | None = None) -> Iterator[Path]:
    """Write an output directory whole or not at all (module docstring).

    Parameters
    ----------
    target : str or Path
        The output directory.
    command : str
        Recorded in the manifest.
    scenario_sha256 : str, optional
        Recorded in the manifest.
    force, field, protect
        As :func:`check_target`.
    extra : dict, optional
        More manifest keys.

    Yields
    ------
    Path
        The temporary directory to write every file into.

    Raises
    ------
    InputError
        As :func:`check_target`; file-system errors (``OSError``) propagate after cleanup.
    """
    target = Path(target)
    check_target(target, force=force, field=field, protect=protect)
    # a symlinked target keeps its link: the directory it points to is the one replaced
    final = _resolved(target) if os.path.islink(target) else Path(os.path.abspath(target))
    created = []
    parent = final.parent
    while not parent.exists():
        created.append(parent)
        parent = parent.parent
    tmp = None
    try:
        for d in reversed(created):
            d.mkdir()
        tmp = _sibling(final, "tmp")
        tmp.mkdir()  # mode 0o777 & ~umask, like any directory the user creates
        yield tmp
        write_manifest(tmp, command, scenario_sha256, extra)
        for root, _dirs, _names in os.walk(tmp):
            _fsync_dir(Path(root))
        if target.is_dir() and not force and any(os.scandir(target)) and not is_complete_output(target):
            raise InputError(f"{field}: {target} was changed by someone else while fxtquad was writing; "
                             "nothing was replaced")
        _publish(tmp, final)
        tmp = None
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
            for d in created:  # innermost first; only directories this call made and left empty
                try:
                    d.rmdir()
                except OSError:
                    break


def describe(err: OSError, field: str = "--out") -> str:
    """One line for a file-system error met while writing (``ENOSPC`` -> 'No space left on device')."""
    return one_line(f"{field}: {err.strerror or err}: {str(err.filename or '')[:120]}")
