"""Outputs replaced whole or not at all: files and folders staged beside their target.

A command's outputs (figures, tables, comparison and sweep folders) are written under a
temporary name in the target's own folder, then renamed into place (:func:`os.replace` is
atomic within one file system). An interrupt (Ctrl-C, SIGTERM) or an error before the rename
removes the temporary and leaves the previous output as it was; after the rename the new one
is complete. Temporary names start with ``.`` and end with ``.partial`` (a file keeps its
suffix after that, so that writers that read the format off the name still do).

:func:`check_replaceable` refuses, before any work, to replace a folder that holds files the
command did not make (a campaign folder, the user's own files): ``--force`` replaces a
command's own output, never anything else.

Example
-------
>>> import tempfile
>>> from pathlib import Path
>>> folder = Path(tempfile.mkdtemp())
>>> replace_file(folder / "table.csv", lambda path: path.write_text("a,b\\n"))
>>> sorted(p.name for p in folder.iterdir())
['table.csv']
"""

from __future__ import annotations

import fnmatch
import os
import secrets
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from .errors import RunFolderError

__all__ = ["check_replaceable", "replace_file", "replace_files", "staged_folder", "swap_into_place"]


def _temporary(path: Path, suffix: str = "") -> Path:
    # The name is chosen before anything exists, so an interrupt at any point can remove it.
    return path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.partial{suffix}"


def replace_file(path: str | Path, write: Callable[[Path], object]) -> None:
    """Call ``write(temporary)`` then rename the temporary to ``path``; on any exception (an
    interrupt too) the temporary is removed and ``path`` is as it was."""
    replace_files([(Path(path), write)])


def replace_files(outputs: Sequence[tuple[Path, Callable[[Path], object]]]) -> None:
    """Write every output to its temporary first, then rename them all into place.

    An interrupt while writing leaves every previous file as it was; the renames that follow
    take microseconds each.
    """
    staged: list[tuple[Path, Path]] = []
    try:
        for path, write in outputs:
            path = Path(path)
            temporary = _temporary(path, path.suffix)
            staged.append((temporary, path))
            write(temporary)
        while staged:
            temporary, path = staged[0]
            os.replace(temporary, path)
            staged.pop(0)
    except BaseException:
        for temporary, _ in staged:
            temporary.unlink(missing_ok=True)
        raise


def foreign_files(directory: Path, owned: Sequence[str]) -> list[str]:
    """Names in ``directory`` that match none of the ``owned`` glob patterns, sorted."""
    return sorted(
        entry.name for entry in directory.iterdir() if not any(fnmatch.fnmatchcase(entry.name, p) for p in owned)
    )


def check_replaceable(directory: str | Path, owned: Sequence[str], command: str) -> None:
    """Refuse to replace an existing folder holding anything but ``command``'s own files.

    Parameters
    ----------
    directory : path
        The output folder (it need not exist).
    owned : sequence of str
        Glob patterns of the files ``command`` writes (``"separation-*.png"``).
    command : str
        Named in the message (``"safewing sweep"``).

    Raises
    ------
    RunFolderError
        ``directory`` is a folder with other entries (the message names up to three).
    """
    directory = Path(directory)
    if not directory.is_dir():
        return
    others = foreign_files(directory, owned)
    if others:
        shown = ", ".join(others[:3]) + (f" and {len(others) - 3} more" if len(others) > 3 else "")
        raise RunFolderError(
            f"--out: expected an empty folder or one {command} wrote, got {directory} holding {shown} "
            f"(not replaced, even with --force)"
        )


@contextmanager
def staged_folder(directory: str | Path, owned: Sequence[str], command: str) -> Iterator[Path]:
    """A temporary sibling folder to fill; it replaces ``directory`` when the block ends.

    The previous ``directory`` is moved aside, the new one renamed into place and the old one
    removed; an exception (an interrupt too) inside the block removes the staging folder and
    leaves ``directory`` as it was. :func:`check_replaceable` runs first.
    """
    directory = Path(directory).absolute()
    check_replaceable(directory, owned, command)
    directory.parent.mkdir(parents=True, exist_ok=True)
    staging = _temporary(directory)
    try:
        staging.mkdir()
        yield staging
        swap_into_place(staging, directory)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def swap_into_place(staging: Path, directory: Path) -> None:
    """Rename ``staging`` to ``directory``; an existing one is moved aside first, then removed
    (an interrupt during the swap puts it back)."""
    if not directory.exists():
        os.replace(staging, directory)
        return
    aside = Path(tempfile.mkdtemp(prefix=f".{directory.name}.", suffix=".old", dir=directory.absolute().parent))
    os.rmdir(aside)
    os.replace(directory, aside)
    try:
        os.replace(staging, directory)
    except BaseException:
        os.replace(aside, directory)
        raise
    shutil.rmtree(aside, ignore_errors=True)
