"""Showing a run folder: ``safewing replay`` (an HTML page) and ``safewing animate`` (GIF or MP4)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import RunFolderError
from ..runs import load_run
from ._common import EXIT_OK, Progress, Subparsers, warn


def register(subparsers: Subparsers) -> None:
    """Add replay and animate."""
    p = subparsers.add_parser("replay", help="write a self-contained HTML replay of a run folder")
    p.add_argument("run_dir")
    p.add_argument("--out", default=None, help="the .html file (default: RUN_DIR/replay.html)")
    p.add_argument("--stride", type=int, default=None, help="keep every N-th recorded frame (default: all)")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.set_defaults(func=cmd_replay)

    p = subparsers.add_parser("animate", help="render a run folder to a GIF or MP4")
    p.add_argument("run_dir")
    p.add_argument("--out", required=True, help="FILE.gif or FILE.mp4")
    p.add_argument("--fps", type=int, default=20)
    p.add_argument("--stride", type=int, default=None, help="draw every N-th recorded frame")
    p.add_argument("--max-frames", type=int, default=300, help="without --stride: at most this many frames")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=cmd_animate)


def _refuse_existing(out: Path, force: bool, suffixes: tuple[str, ...]) -> None:
    if out.suffix.lower() not in suffixes:
        raise RunFolderError(f"--out: expected a file ending in {' or '.join(suffixes)}, got {str(out)!r}")
    if out.exists() and not force:
        raise RunFolderError(f"--out: {out} exists (pass --force to replace it)")


def cmd_replay(args: argparse.Namespace) -> int:
    """``safewing replay``: write a self-contained HTML replay of a run folder."""
    from ..replay import write_replay

    directory = Path(args.run_dir)
    out = Path(args.out) if args.out is not None else directory / "replay.html"
    _refuse_existing(out, args.force, (".html", ".htm"))
    result = load_run(directory)
    if "replay.frame_offsets" not in result.extras:
        warn(
            f"{directory} was run without the replay recorder (safewing run --replay): the page shows "
            "positions, statuses and sensed pairs, but no h~ and no active rows"
        )
    path = write_replay(result, out, stride=args.stride)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return EXIT_OK


def cmd_animate(args: argparse.Namespace) -> int:
    """``safewing animate``: render a run folder to a GIF or MP4."""
    from ..replay import write_animation

    out = Path(args.out)
    _refuse_existing(out, args.force, (".gif", ".mp4"))
    result = load_run(Path(args.run_dir))
    frames = write_animation(
        result, out, fps=args.fps, stride=args.stride, max_frames=args.max_frames,
        progress=Progress(f"animate {out.name}", args.quiet, unit="frames"),
    )  # fmt: skip
    print(f"wrote {out} ({frames} frames, {out.stat().st_size / 1e6:.2f} MB)")
    return EXIT_OK
