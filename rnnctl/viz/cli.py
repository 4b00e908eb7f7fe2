"""Command-line parts of the viewer: ``simulate --html/--gif/--mp4/--speed`` and ``rnnctl replay``.

:mod:`rnnctl.cli` hooks these in: :func:`add_simulate_arguments` on the ``simulate``
parser, :func:`write_extras` after the run folder is written, and :func:`add_replay_parser`
for the ``replay`` command. Nothing here imports matplotlib or meshcat until a flag asks
for its output.
"""

from __future__ import annotations

import argparse
import math
import shutil
from pathlib import Path


def _speed(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number (1 = real time), got {text!r}")
    return value


class _NeedsFFmpeg(argparse.Action):
    """``--mp4``: refuse at once, in one line, when ffmpeg is not on PATH (before a run)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=False, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        if shutil.which("ffmpeg") is None:
            parser.error(
                f"{option_string} needs ffmpeg on PATH (apt-get install ffmpeg); --gif needs nothing"
            )
        setattr(namespace, self.dest, True)


def _add_animation_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--gif", action="store_true", help="write animation.gif of the snapshot view")
    parser.add_argument("--mp4", action=_NeedsFFmpeg, help="write animation.mp4 (needs ffmpeg)")
    parser.add_argument(
        "--speed", type=_speed, default=1.0, metavar="X", help="animation speed factor (default 1: real time)"
    )


def add_simulate_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--html``, ``--gif``, ``--mp4`` and ``--speed`` to the ``simulate`` parser."""
    parser.add_argument("--html", action="store_true", help="write replay.html, a 3-D replay for a browser")
    _add_animation_arguments(parser)


def write_extras(
    args: argparse.Namespace, result, out_dir: Path, html: bool | None = None, announce: bool = True
) -> list[Path]:
    """Write what the flags ask for into ``out_dir``; return the paths (and print them).

    Args:
        args: Parsed arguments with ``gif``, ``mp4``, ``speed`` (and ``html``).
        result: A ``SimulationResult`` or a :class:`rnnctl.viz.RunFolder`.
        out_dir: The run folder (``simulate`` writes into its staging folder).
        html: Write ``replay.html``; default ``args.html``.
        announce: Print one line per file written.
    """
    out_dir = Path(out_dir)
    written = []
    if args.html if html is None else html:
        from rnnctl.viz.replay import write_replay

        written.append(write_replay(result, out_dir / "replay.html"))
    if args.gif or args.mp4:
        from rnnctl.viz.animation import write_animation

        for ext in ("gif", "mp4"):
            if getattr(args, ext):
                written.append(write_animation(result, out_dir / f"animation.{ext}", speed=args.speed))
    if announce:
        for path in written:
            print(f"  wrote {path}")
    return written


def _cmd_replay(args: argparse.Namespace) -> int:
    from rnnctl.sim.run_folder import load_run

    run = load_run(args.run_dir)
    write_extras(args, run, run.path, html=True)
    return 0


def add_replay_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``replay OUT_DIR`` command (writes replay.html, and animations on request)."""
    p = subparsers.add_parser(
        "replay",
        help="write replay.html (and --gif/--mp4) from a run folder written by simulate",
        description="Rebuild a run from its folder (metrics.json, trajectory.npz, scenario.toml) and write "
        "replay.html into it; --gif/--mp4 also write the animations.",
    )
    p.add_argument("run_dir", metavar="OUT_DIR", help="a run folder written by `rnnctl simulate`")
    _add_animation_arguments(p)
    p.set_defaults(func=_cmd_replay)
    return p
