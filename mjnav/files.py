"""Files that survive crashes and second runs: atomic writes, JSONL records, output locks.

A leaf module (the standard library only), so that mapping and policy use the same three
things as the simulator:

- :func:`atomic_path` / :func:`write_atomic`: write to a temporary name beside the target,
  then rename it into place (a crash never leaves half a file; readers see the old file or
  the new one) — the one way every record, checkpoint, video and cache file is written.
- :func:`read_jsonl`: the records of a JSON-lines file that is appended to as work finishes (a
  run killed mid-write leaves a torn last line: skipped and reported); :func:`unique_records`
  refuses a results file that holds one key twice instead of letting it be averaged twice.
- :class:`OutputLock`: a run owns its output (a folder or a file) while it runs. A second run
  on it refuses at once, naming the process that holds it and what to do. The lock is an
  ``flock`` on a small file (``<folder>/.lock``, or ``<output>.lock`` beside a file or a folder
  renamed into place whole): the kernel drops it when
  its process ends however it ends, so a killed run's output is taken over by the next run.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import sys
import time
from collections.abc import Callable, Hashable, Iterable, Iterator
from pathlib import Path

from mjnav.errors import ConfigError


class OutputInUse(ConfigError):
    """Another run holds the output this run was asked to write."""


class DuplicateRecords(ConfigError):
    """A results file holds one key twice (two runs wrote into one output)."""


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary name beside ``path`` to write the file under — the same folder (the rename
    is atomic) and the same suffix (writers that read the format from it, cv2, np.savez) —
    renamed over ``path`` when the block ends, removed when it raises."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """``data`` into ``path`` through a temporary file in the same folder and a rename."""
    with atomic_path(path) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data)
    return Path(path)


def portable(obj, root: str | Path | None = None):
    """``obj`` (nested dicts, lists, strings) with every absolute path under ``root`` (default:
    the current folder, where the tools run: the repository) written relative to it — also
    inside longer strings (a command line) — so that committed records name no machine's
    folders."""
    prefix = str(Path(root or Path.cwd()).resolve()).rstrip("/") + "/"
    if isinstance(obj, str):
        return obj.replace(prefix, "")
    if isinstance(obj, dict):
        return {k: portable(v, prefix) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return type(obj)(portable(v, prefix) for v in obj)
    return obj


def write_json(path: str | Path, obj, indent: int | None = 1, **kw) -> Path:
    """``obj`` as JSON, atomically (:func:`write_atomic`)."""
    return write_atomic(path, json.dumps(obj, indent=indent, **kw) + "\n")


def write_jsonl(path: str | Path, records: Iterable[dict]) -> Path:
    """One JSON record per line, atomically."""
    return write_atomic(path, "".join(json.dumps(r) + "\n" for r in records))


def read_jsonl(path: str | Path) -> tuple[list[dict], bool]:
    """The records of a JSON-lines file (none if it does not exist) and whether every line
    parsed (False: a torn line, left by a run killed while writing it, was skipped)."""
    path = Path(path)
    if not path.exists():
        return [], True
    out, clean = [], True
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            clean = False
    return out, clean


def unique_records(
    records: list[dict], key: Callable[[dict], Hashable], source: str, what: str = "record"
) -> list[dict]:
    """``records`` unchanged if no two share ``key``; else :class:`DuplicateRecords` naming
    ``source``, the first key found twice and how many there are."""
    seen, dup = set(), []
    for r in records:
        k = key(r)
        if k in seen:
            dup.append(k)
        seen.add(k)
    if dup:
        raise DuplicateRecords(
            f"{source}: {len(dup)} {what}s appear twice (e.g. {dup[0]!r}): two runs wrote into "
            "one output; delete the duplicates (or the folder) and run again, one run per output"
        )
    return records


def _holder(path: Path) -> dict:
    try:
        return json.loads(path.read_text() or "{}")
    except (OSError, json.JSONDecodeError):
        return {}


class OutputLock:
    """Hold ``output`` (a folder, or a file: see the module docstring) for one run.

    ``with OutputLock(out, "evaluate"):`` … — refuses with :class:`OutputInUse` when another
    process holds it. Re-entrant within a process (a nested tool call on the same output)."""

    _held: dict[str, int] = {}  # lock path -> depth, this process

    def __init__(self, output: str | Path, what: str = "run", beside: bool | None = None):
        output = Path(output)
        self.output, self.what = output, what
        if beside is None:  # a folder holds its lock; a file (a name with a suffix) has it beside
            beside = not output.is_dir() and bool(output.suffix)
        # beside=True for a folder that is renamed into place whole (a bundle)
        self.path = Path(f"{output}.lock") if beside else output / ".lock"
        self.fd: int | None = None

    def acquire(self) -> OutputLock:
        key = str(self.path.resolve())
        if key in OutputLock._held:
            OutputLock._held[key] += 1
            return self
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                h = _holder(self.path)
                who = f"process {h.get('pid', '?')} on {h.get('host', '?')}"
                since = h.get("started", "?")
                cmd = h.get("command", "")
                raise OutputInUse(
                    f"{self.output} is in use by {who} ({h.get('what', 'a run')} since {since}"
                    + (f": {cmd}" if cmd else "")
                    + "); wait for it to finish, or set output= elsewhere"
                ) from None
            # the file may have been removed by its last holder between open and lock
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        info = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "what": self.what,
            "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "command": " ".join(sys.argv)[:500],
        }
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(info).encode(), 0)
        self.fd = fd
        OutputLock._held[key] = 1
        return self

    def release(self) -> None:
        key = str(self.path.resolve())
        depth = OutputLock._held.get(key, 0)
        if depth > 1:
            OutputLock._held[key] = depth - 1
            return
        OutputLock._held.pop(key, None)
        if self.fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)  # before the unlock: no one locks a removed file
        finally:
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
