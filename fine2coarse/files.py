"""Writing output files safely: atomic writes, append-only JSON lines, and a lock per output folder.

    >>> atomic_write_json(out / "metrics.json", table)          # doctest: +SKIP
    >>> with FolderLock(out, "train"):                           # doctest: +SKIP
    ...     ...                                                  # a second process stops at once

Atomic writes go to a temporary name beside the target that is unique per process and call
(``NAME.f2c-tmp-<pid>-<random>``, a marker no user file has) and are renamed over the target (``os.replace``),
so a reader sees the old file or the new one, never half of one, and two processes never write the same
temporary file. Only regular files are replaced: a target that is a symlink, a device or a FIFO is refused
(`check_output_file`), and `check_apart` refuses an output that is, holds or lies inside an input.

`FolderLock` puts ``FOLDER/.fine2coarse.lock`` holding the owner's PID, host and command. A second
process that wants the folder stops with "FOLDER is in use by process PID (command)". A lock whose
process is gone (same host, the PID no longer runs) is stale and is taken over. The lock is re-entrant
within a process (the demo runs `evaluate` inside its own lock) and released on exit.

`read_jsonl` reads an append-only JSON-lines file (log.jsonl, per-shape rows, the prepare journal): a
line that does not parse (the torn last line of a killed run) is skipped; the writers rewrite such a
file atomically before they append to it again.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import socket
import stat
from pathlib import Path

LOCK_NAME = ".fine2coarse.lock"


# -------------------------------------------------------------------------------------------------
# Atomic writes
TEMPORARY_MARKER = ".f2c-tmp-"


def temporary_path(path: str | Path, suffix: str = "") -> Path:
    """A temporary name beside `path`, unique per process and call (``NAME.f2c-tmp-PID-RANDOM``); `suffix` keeps an
    extension (``.gif``) for writers that pick the format from the name."""
    path = Path(path)
    return path.with_name(f"{path.name}{TEMPORARY_MARKER}{os.getpid()}-{secrets.token_hex(4)}{suffix}")


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISLNK, "symlink"), (stat.S_ISDIR, "folder"), (stat.S_ISCHR, "device"),
                       (stat.S_ISBLK, "device"), (stat.S_ISFIFO, "FIFO"), (stat.S_ISSOCK, "socket")):
        if test(mode):
            return name
    return "special file"


def check_output_file(path: str | Path, option: str = "") -> Path:
    """`path` as an output file: new, or an existing regular file (replaced atomically). A symlink, device, FIFO,
    socket or folder there raises ValueError in one line (os.replace would put a regular file in its place)."""
    path = Path(path)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return path
    except OSError:
        return path  # unreadable: the write itself says why
    if not stat.S_ISREG(mode):
        where = f"{option} {path}" if option else str(path)
        raise ValueError(f"{where}: is a {_kind(mode)}, not a regular file; expected a new path or a regular file "
                         "to replace")
    return path


def check_apart(out: str | Path, inputs, option: str = "--out", folder: bool = True) -> None:
    """Refuse (ValueError, one line) an output `out` that is an input, lies inside an input folder or, for an output
    folder, holds an input. inputs: (label, path) pairs; None paths are ignored."""
    o = Path(out).resolve()
    for label, p in inputs:
        if p is None or not os.path.lexists(p):  # nothing there to write over (or a spec such as procedural:chair)
            continue
        i = Path(p).resolve()
        if o == i:
            why = "is"
        elif i.is_dir() and o.is_relative_to(i):
            why = "lies inside"
        elif folder and i.is_relative_to(o):
            why = "holds"
        else:
            continue
        raise ValueError(f"{option} {out}: {why} the input {label} {p}; expected an output "
                         f"{'folder' if folder else 'file'} apart from the inputs (they are never written)")


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str = ""):
    """Yield a temporary path to write; on success it replaces `path`, on failure it is removed. `path` must be new
    or a regular file (check_output_file)."""
    path = check_output_file(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_path(path, suffix)
    try:
        yield tmp
        check_output_file(path)  # made a symlink or a FIFO while we wrote: still never replaced
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


_TEMPORARY = re.compile(re.escape(TEMPORARY_MARKER) + r"(\d+)-[0-9a-f]{8}(\.\w+)?$")


def remove_stray_temporaries(folder: str | Path) -> int:
    """Remove the temporary files that killed writers left under `folder`: only names `temporary_path` makes, of a
    process that no longer runs (a user's NAME.tmp is never touched). Call it holding the folder's lock. -> how many."""
    n = 0
    for p in Path(folder).rglob(f"*{TEMPORARY_MARKER}*"):
        m = _TEMPORARY.search(p.name)
        if m is None or not p.is_file() or p.is_symlink():
            continue
        pid = int(m.group(1))
        if pid != os.getpid() and _alive(pid):
            continue
        with contextlib.suppress(OSError):
            p.unlink()
            n += 1
    return n


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def atomic_write_json(path: str | Path, obj, **dump_kwargs) -> None:
    atomic_write_text(path, json.dumps(obj, **dump_kwargs))


def finite_json(obj):
    """`obj` with every NaN or infinite float (numpy's too) as None: JSON has no NaN, and a reader of the file
    (another language, a strict parser) would fail on Python's `NaN`."""
    import math

    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v) for v in obj]
    if isinstance(obj, float) or type(obj).__name__ in ("float32", "float64", "float16"):
        return float(obj) if math.isfinite(obj) else None
    return obj


def write_json(path: str | Path, obj) -> None:
    """A command's JSON result (table, groups, clusters, ...), atomically, one-space indented; NaN and infinite
    numbers are written as null (finite_json)."""
    atomic_write_json(path, finite_json(obj), indent=1, allow_nan=False)


def atomic_torch_save(obj, path: str | Path) -> None:
    import torch

    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


def file_hash(path: str | Path) -> str:
    """sha256 of a file's bytes (what keys a rerun to a checkpoint's content, not its name or time)."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# -------------------------------------------------------------------------------------------------
# JSON lines
def read_jsonl(path: str | Path) -> list:
    """The parsed lines of a JSON-lines file ([] when it does not exist); lines that do not parse
    (a torn last line) are skipped, blank lines too."""
    path = Path(path)
    if not path.is_file():
        return []
    out = []
    for line in path.read_text(errors="replace").splitlines():
        if not line.strip():
            continue
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


def write_jsonl(path: str | Path, records) -> None:
    """Rewrite a JSON-lines file atomically (one object per line)."""
    atomic_write_text(path, "".join(json.dumps(r) + "\n" for r in records))


# -------------------------------------------------------------------------------------------------
# Checking an output folder
def ensure_output_dir(path: str | Path, option: str = "--out") -> Path:
    """Make the output folder `path` (and its parents) or raise ValueError saying why it cannot be one."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{option} {path}: is a file, expected a folder (or a path where one can be made)")
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = temporary_path(path / ".write-test")
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise ValueError(f"{option} {path}: cannot write there ({e.strerror or e}); "
                         "expected a writable folder") from None
    return path


# -------------------------------------------------------------------------------------------------
# Locks
class FolderInUse(RuntimeError):
    """Another live process holds the lock of an output folder."""


_held: dict[Path, int] = {}  # lock files this process holds -> nesting depth


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        return True
    return True


def _read_owner(lock: Path) -> dict | None:
    try:
        owner = json.loads(lock.read_text())
        return owner if isinstance(owner, dict) and isinstance(owner.get("pid"), int) else None
    except (OSError, ValueError):
        return None


class FolderLock:
    """``with FolderLock(folder, "train"):`` holds FOLDER/.fine2coarse.lock (see the module docstring).

    Raises FolderInUse when a live process holds it. The folder is created if needed.
    """

    def __init__(self, folder: str | Path, command: str = ""):
        self.folder = Path(folder)
        self.lock = self.folder / LOCK_NAME
        self.command = command

    def _mine(self) -> dict:
        return {"pid": os.getpid(), "host": socket.gethostname(), "command": self.command}

    def acquire(self) -> "FolderLock":
        self.folder.mkdir(parents=True, exist_ok=True)
        key = self.lock.resolve()
        if key in _held:
            _held[key] += 1
            return self
        mine = self._mine()
        for _ in range(3):
            tmp = temporary_path(self.lock)
            tmp.write_text(json.dumps(mine))
            try:
                os.link(tmp, self.lock)  # atomic: fails when the lock exists, never leaves it half-written
                tmp.unlink()
                _held[key] = 1
                return self
            except FileExistsError:
                tmp.unlink()
            except OSError:  # a file system without hard links
                tmp.unlink()
                try:
                    fd = os.open(self.lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
                except FileExistsError:
                    pass
                else:
                    with os.fdopen(fd, "w") as f:
                        f.write(json.dumps(mine))
                    _held[key] = 1
                    return self
            owner = _read_owner(self.lock)
            if owner is not None and owner["pid"] != os.getpid() and (
                    owner.get("host") != mine["host"] or _alive(owner["pid"])):
                what = f" ({owner['command']})" if owner.get("command") else ""
                where = "" if owner.get("host") == mine["host"] else f" on {owner.get('host')}"
                raise FolderInUse(
                    f"{self.folder} is in use by process {owner['pid']}{where}{what}; wait for it to finish, "
                    f"or remove {self.lock} if that process is gone"
                )
            # stale (a dead process, or unreadable): take it over, then check that we won
            with contextlib.suppress(FileNotFoundError):
                self.lock.unlink()
        raise FolderInUse(f"{self.folder}: could not take its lock {self.lock}; another process keeps taking it")

    def release(self) -> None:
        key = self.lock.resolve()
        depth = _held.get(key, 0)
        if depth > 1:
            _held[key] = depth - 1
            return
        _held.pop(key, None)
        owner = _read_owner(self.lock)
        if owner is not None and owner["pid"] == os.getpid():
            with contextlib.suppress(FileNotFoundError):
                self.lock.unlink()

    def __enter__(self) -> "FolderLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
