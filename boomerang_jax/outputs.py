"""The files a command writes: checked before the work, staged during it, and moved into
place at the end, each atomically, so that no work is lost to a bad path.

- `check_folder` and `check_file` refuse an output path before anything is computed:
  a folder that is a file, a file that is a folder, a place that cannot be written
  (probed by creating and removing a temporary file in the nearest existing folder).
- `atomic_write_text` writes a file through a temporary file renamed over the target
  (`os.replace`: a reader sees the old file or the new one, never half a file).
- `write_or_fall_back` writes a command's results and, if writing still fails at the
  end, writes them to a new temporary folder instead and says where.
"""

import contextlib
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from .validation import DesignError

T = TypeVar("T")


def _existing_ancestor(path: Path) -> Path:
    """The nearest folder above ``path`` (or ``path`` itself) that exists."""
    path = path.absolute()
    while not path.exists():
        path = path.parent
    return path


def _writable(folder: Path) -> str | None:
    """Why ``folder`` cannot take a new file, or None if a probe file could be written."""
    if not folder.is_dir():
        return f"{folder} is a file, not a folder"
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        return f"{folder} cannot be written ({error.strerror or error})"
    return None


def check_folder(path, flag: str) -> Path:
    """``path`` as an output folder (made later, with its parents), or a one-line
    `DesignError` naming ``flag`` if it is a file or cannot be made and written."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise DesignError(f"{flag} {path}: is a file; give a folder")
    why = _writable(_existing_ancestor(path))
    if why is not None:
        raise DesignError(f"{flag} {path}: {why}")
    return path


def check_file(path, flag: str, suffixes: tuple[str, ...] | None = None) -> Path:
    """``path`` as an output file, or a one-line `DesignError` naming ``flag`` if it is
    a folder, is in a folder that does not exist (more likely a typo than a wish for a
    new folder), has a suffix outside ``suffixes`` (lower case, with the dot) or cannot
    be written. An existing file is replaced."""
    path = Path(path)
    if path.is_dir():
        raise DesignError(f"{flag} {path}: is a folder; give a file path")
    folder = path.absolute().parent
    if folder.exists() and not folder.is_dir():
        raise DesignError(f"{flag} {path}: {folder} is a file, not a folder")
    if not folder.is_dir():
        raise DesignError(f"{flag} {path}: is in a folder that does not exist")
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise DesignError(
            f"{flag} {path}: the file type {path.suffix or '(none)'!r} is not one of "
            f"{', '.join(suffixes)}"
        )
    why = _writable(_existing_ancestor(path.parent))
    if why is not None:
        raise DesignError(f"{flag} {path}: {why}")
    return path


@contextlib.contextmanager
def atomic_path(path):
    """A temporary path beside ``path`` (with the same suffix, so that a writer that
    goes by the suffix writes the same format) to write to; renamed over ``path`` when
    the block ends without an error, removed either way. Parent folders are made."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        yield partial
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file renamed over it."""
    with atomic_path(path) as partial:
        partial.write_text(text, encoding="utf-8")
    return Path(path)


def write_or_fall_back(write: Callable[[Callable[[Path], Path]], T], command: str) -> T:
    """Run ``write(place)``, which writes a command's files at ``place(path)`` for each
    target ``path``; if it raises `OSError` (the disk filled, the folder vanished after
    `check_folder`), run it again with every target moved into a new temporary folder,
    print where on stderr, and return what the second run returns. The results are
    computed before; only the writing (and what it recomputes) is repeated."""
    try:
        return write(Path)
    except OSError as error:
        fallback = Path(tempfile.mkdtemp(prefix=f"boomerang-{command}-"))
        print(
            f"boomerang {command}: warning: could not write the results "
            f"({error.strerror or error}: {error.filename or ''}); writing them to "
            f"{fallback} instead",
            file=sys.stderr,
        )
        return write(lambda path: fallback / Path(path).name)
