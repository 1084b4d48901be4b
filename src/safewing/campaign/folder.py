"""A campaign's folder: create it (spec file and empty ledger) or check it, lock it, read its spec.

:func:`prepare_folder` creates ``DIR/spec.toml`` (``safewing.campaign.spec.spec_to_toml``)
and an empty ledger, or checks that the folder there is this campaign's (the ledger's digest).
:func:`exclusive_lock` holds an exclusive ``flock`` on ``DIR/.campaign.lock`` while a driver runs
(the OS releases it when the process ends, even by ``kill -9``), so a second driver on the same
folder is refused; the driver takes it *before* it creates anything in the folder, and
:func:`check_folder` refuses, changing nothing, a folder that is not (or cannot become) this
campaign's. Temporary files have names of their own (:func:`partial_name`).
:func:`load_folder_spec` reads the spec back, checked against the ledger.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import tomllib
from collections.abc import Iterator
from pathlib import Path

from .._version import __version__
from ..errors import RunFolderError, ScenarioError
from .ledger import LEDGER_NAME, check_ledger, create_ledger, utc_now
from .spec import CampaignSpec, spec_from_dict, spec_to_toml

__all__ = [
    "LOCK_NAME",
    "SPEC_NAME",
    "check_folder",
    "exclusive_lock",
    "is_campaign_folder",
    "load_folder_spec",
    "partial_name",
    "prepare_folder",
]

SPEC_NAME = "spec.toml"
LOCK_NAME = ".campaign.lock"


def load_folder_spec(directory: str | Path) -> CampaignSpec:
    """The spec a campaign folder was made with (``spec.toml``), checked against its ledger."""
    directory = Path(directory)
    path = directory / SPEC_NAME
    meta = check_ledger(directory / LEDGER_NAME)
    try:
        spec = spec_from_dict(tomllib.loads(path.read_text(encoding="utf-8")))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, ScenarioError) as exc:
        raise RunFolderError(f"{path}: expected the campaign's spec file, cannot read it ({exc})") from None
    if spec.digest != meta.get("digest"):
        raise RunFolderError(
            f"{path}: expected the spec of the ledger (digest {meta.get('digest', '?')[:12]}), got another"
        )
    return spec


def partial_name(target: Path) -> Path:
    """A temporary name beside ``target`` that no other process uses (pid and random digits)."""
    return target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.partial")


def _write_spec(directory: Path, spec: CampaignSpec) -> None:
    partial = partial_name(directory / SPEC_NAME)
    try:
        partial.write_text(spec_to_toml(spec), encoding="utf-8")
        os.replace(partial, directory / SPEC_NAME)
    finally:
        partial.unlink(missing_ok=True)


def check_folder(directory: str | Path, spec: CampaignSpec) -> bool:
    """Check, changing nothing, that ``directory`` can be this campaign's folder; whether it holds its ledger.

    Raises
    ------
    RunFolderError
        The folder holds the ledger of another campaign, or files but no ledger (a
        ``spec.toml`` of the user's own included: only one safewing wrote for this very spec is
        taken), or is a file, or is not a folder name.
    """
    directory = Path(directory)
    ledger = directory / LEDGER_NAME
    if str(directory) in ("", "."):
        raise RunFolderError(f"--out: expected a folder name, got {str(directory)!r}")
    if directory.exists() and not directory.is_dir():
        raise RunFolderError(f"--out: expected a folder, got the file {directory}")
    if ledger.exists() or ledger.is_symlink():
        check_ledger(ledger, spec.digest)
        return True
    if directory.exists():
        others = [p.name for p in directory.iterdir() if p.name != SPEC_NAME and not p.name.startswith(".")]
        if others:
            raise RunFolderError(
                f"--out: {directory} exists and holds no campaign ledger ({others[0]}, ...); choose a new folder"
            )
        own = directory / SPEC_NAME
        if own.exists() or own.is_symlink():
            try:
                ours = own.is_file() and own.read_text(encoding="utf-8") == spec_to_toml(spec)
            except (OSError, UnicodeDecodeError):
                ours = False
            if not ours:
                raise RunFolderError(
                    f"--out: {directory} holds a {SPEC_NAME} that is not this campaign's and no ledger; "
                    "choose a new folder (the file is left as it is)"
                )
    return False


def prepare_folder(directory: str | Path, spec: CampaignSpec, total: int) -> Path:
    """Create the campaign folder (empty ledger, then spec file) or check the one there; the ledger path.

    Call it holding :func:`exclusive_lock` (the folder is checked again under the lock).

    Raises
    ------
    RunFolderError
        As :func:`check_folder` (nothing is changed).
    """
    directory = Path(directory)
    ledger = directory / LEDGER_NAME
    if check_folder(directory, spec):
        if not (directory / SPEC_NAME).exists():  # the ledger proves it is this campaign's folder
            _write_spec(directory, spec)
        return ledger
    directory.mkdir(parents=True, exist_ok=True)
    create_ledger(
        ledger,
        {"campaign": spec.name, "digest": spec.digest, "engine": f"safewing {__version__}", "jobs": str(total),
         "created_at": utc_now()},
    )  # fmt: skip
    _write_spec(directory, spec)
    return ledger


@contextlib.contextmanager
def exclusive_lock(directory: Path) -> Iterator[None]:
    """Hold an exclusive lock on the folder (released by the OS when the process dies, even by kill -9)."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock, the ledger's primary key still keeps rows unique
        yield
        return
    directory.mkdir(parents=True, exist_ok=True)
    handle = open(directory / LOCK_NAME, "a+")
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise RunFolderError(f"--out: another safewing campaign is running in {directory}") from None
        yield
    finally:
        handle.close()


def is_campaign_folder(directory: str | Path) -> bool:
    """Whether ``directory`` holds a campaign ledger (a campaign's folder, never replaced by a run folder)."""
    directory = Path(directory)
    return (directory / LEDGER_NAME).exists() or (directory / LOCK_NAME).exists()
