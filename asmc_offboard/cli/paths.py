"""Command-line values checked before any work is done: an unwritable or misnamed output path,
or a flag value argparse cannot check, is one line naming the flag and the value (exit 2)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from asmc_offboard.errors import AsmcError


class UsageError(AsmcError):
    """A command-line flag with a value it cannot take, or flags that do not go together: the
    message names the flag, the value and what is allowed."""


class PathError(UsageError):
    """A path given on the command line cannot be used for what the flag asks."""


def _probe(folder: Path, problem: str) -> None:
    """Make and remove an empty folder in `folder`: the one test of writability that also holds
    for root, read-only mounts and pseudo file systems (/proc), where os.access says yes."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".asmc-probe-", dir=folder))
    except OSError as exc:
        raise PathError(f"{problem} ({exc.strerror or exc})") from None


def _creatable(path: Path, flag: str, what: str) -> None:
    """The nearest existing ancestor of `path` must be a folder this user may write in."""
    ancestor = path.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise PathError(f"{flag} {path}: {ancestor} is a file, so no {what} can be made under it")
    _probe(ancestor, f"{flag} {path}: cannot write in {ancestor}")


def output_dir(path: Path, flag: str) -> Path:
    """A folder to write into: existing and writable, or creatable."""
    if path.exists():
        if not path.is_dir():
            raise PathError(f"{flag} {path}: is an existing file; {flag} takes a folder")
        _probe(path, f"{flag} {path}: cannot write in this folder")
        return path
    _creatable(path, flag, "folder")
    return path


def output_file(path: Path, flag: str) -> Path:
    """A file to (over)write: not a folder, in a folder that exists and is writable or can be
    made."""
    if path.is_dir():
        raise PathError(f"{flag} {path}: is a folder; {flag} takes a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise PathError(f"{flag} {path}: cannot overwrite this file (permission denied)")
    if path.parent.is_dir():
        _probe(path.parent, f"{flag} {path}: cannot write in {path.parent}")
    else:
        _creatable(path, flag, "file")
    return path
