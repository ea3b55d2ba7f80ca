"""``acnfc figures``: draw the documentation's figures into docs/images (or --out).

    acnfc figures --list                          # every figure's name, file and what it shows
    acnfc figures --overwrite                     # redraw them all in docs/images
    acnfc figures --only 'fig0*' --out /tmp/figs  # the paper's Figs. 5-9 elsewhere

The figures are ``sims.output.figures``'s: the paper's membership functions (Figs. 5-13) and fuzzy critic
surfaces, the trajectory library, a figure-eight flight and a rendered camera frame. Every argument is checked,
and every file to be written, before anything is drawn.
"""

from __future__ import annotations

import fnmatch
import importlib
import os
import secrets
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from sims.cli.common import ArgumentParser, check_writable_folder, int_in, run_main

if TYPE_CHECKING:
    from sims.output.figures import DocFigure

__all__ = ["build_parser", "main", "run"]

PROG = "acnfc figures"


def build_parser() -> ArgumentParser:
    """The command's parser (its --help is the command's reference)."""
    parser = ArgumentParser(
        prog=PROG,
        description="Draw the documentation's figures as PNG files: the paper's membership functions (Figs. 5-13, "
                    "Tables 2, 4, 5), each fuzzy critic's surface r(e, e_dot) (Tables 4-6), the built-in "
                    "trajectories, the default figure-eight flown by the ACNFC and the geometric baseline, and the "
                    "tracking camera's view of the paper's spiral. Needs matplotlib (the plots extra); the rendered "
                    "frame needs offscreen OpenGL instead (MUJOCO_GL=egl headless, docs/watching.md).",
        epilog="An existing file is never replaced without --overwrite: the command stops before drawing anything. "
               "Without OpenGL the rendered frame is skipped with a message on stderr (the others are drawn) unless "
               "--only names it. Exit status: 0 every chosen figure written (all but a skipped rendered frame); 2 "
               "nothing written: a bad argument, an existing file, missing matplotlib, or no OpenGL for a rendered frame "
               "--only names; 130 interrupted.")
    parser.add_argument("--out", type=Path, default=Path("docs/images"), metavar="DIR",
                        help="folder for the PNGs, created if missing (default docs/images)")
    parser.add_argument("--only", action="extend", nargs="+", metavar="GLOB", default=None,
                        help="draw only the figures whose name matches one of these globs, e.g. trajectories or "
                             "'fig0*' or 'critic_surface_*' (default: all); --list names them")
    parser.add_argument("--list", action="store_true",
                        help="print the chosen figures' names, files and contents, and exit without drawing")
    parser.add_argument("--dpi", type=int_in(1, 1000, "a 12 x 7.6 in figure at 1000 dpi is already 91 megapixels"),
                        default=110, metavar="N",
                        help="resolution of the drawn figures (default 110; the rendered frame is 640 x 360 px "
                             "whatever N is)")
    parser.add_argument("--overwrite", action="store_true", help="replace figures that already exist in --out")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Runs the command; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    from sims.output.figures import DOC_FIGURES

    patterns = args.only or ["*"]
    for pattern in patterns:
        if not any(fnmatch.fnmatchcase(name, pattern) for name in DOC_FIGURES):
            parser.error(f"no figure is named {pattern!r} or matches it ('{PROG} --list' names them all)")
    chosen = [figure for name, figure in DOC_FIGURES.items()
              if any(fnmatch.fnmatchcase(name, pattern) for pattern in patterns)]
    if args.list:
        width = max(len(figure.name) for figure in chosen)
        files = max(len(figure.filename) for figure in chosen)
        for figure in chosen:
            print(f"{figure.name:<{width}}  {figure.filename:<{files}}  {figure.description}")
        return 0

    try:
        check_writable_folder(args.out, what="--out")
    except ValueError as error:
        parser.error(str(error))
    if any(figure.needs_matplotlib for figure in chosen):
        try:
            importlib.import_module("matplotlib")
        except ImportError:
            from acnfc.figures import MISSING_MATPLOTLIB

            parser.error(MISSING_MATPLOTLIB)
    targets = [args.out / figure.filename for figure in chosen]
    folders = [path for path in targets if path.is_dir()]
    if folders:
        parser.error(f"{folders[0]} is a folder, not a figure; move it or choose another --out")
    existing = [path for path in targets if path.exists()]
    if existing and not args.overwrite:
        more = f" (and {len(existing) - 1} more of the {len(targets)} chosen)" if len(existing) > 1 else ""
        which = "them" if len(existing) > 1 else "it"
        parser.error(f"{existing[0]} exists{more}; pass --overwrite to replace {which}, or choose another --out")
    skipped: dict[str, str] = {}
    for figure in chosen:
        if figure.needs_rendering:
            from sims.output.figures import rendering_problem

            problem = rendering_problem()
            if problem is not None and figure.name in patterns:
                parser.error(f"{figure.name} needs offscreen rendering: {problem}")
            if problem is not None:
                skipped[figure.name] = problem
                print(f"{PROG}: skipping {figure.name}: {problem}", file=sys.stderr, flush=True)

    args.out.mkdir(parents=True, exist_ok=True)
    drawn = [figure for figure in chosen if figure.name not in skipped]
    for index, figure in enumerate(drawn, start=1):
        target = args.out / figure.filename
        began = time.perf_counter()
        try:
            _write(figure, target, dpi=args.dpi, overwrite=args.overwrite)
        except FileExistsError:
            print(f"{PROG}: error: {target} appeared while the figures were drawn; it was left as it is "
                  f"({index - 1} of {len(drawn)} written)", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print(f"{PROG}: interrupted; {index - 1} of {len(drawn)} figures written", file=sys.stderr)
            return 130
        # flush: the line reaches a log file or a pipe as each figure is done, not at exit
        print(f"[{index}/{len(drawn)}] wrote {target} ({time.perf_counter() - began:.1f} s)", flush=True)
    return 0


def _write(figure: DocFigure, target: Path, *, dpi: int, overwrite: bool) -> None:
    """Draws ``figure`` into a hidden file beside ``target`` and moves it there, so that a failed or interrupted
    drawing leaves neither a half-written PNG nor a damaged earlier one.

    Raises:
      FileExistsError: ``target`` exists and ``overwrite`` is off (it appeared after the command's checks).
    """
    partial = target.with_name(f".{target.stem}-{secrets.token_hex(4)}.png")
    try:
        figure.draw(partial, dpi)
        if overwrite:
            os.replace(partial, target)
        else:
            # A hard link is created only where no file is: nothing the command did not write is replaced,
            # even one made since the checks.
            try:
                os.link(partial, target)
            except FileExistsError:
                raise
            except OSError:  # a file system without hard links
                if target.exists():
                    raise FileExistsError(target) from None
                os.replace(partial, target)
    finally:
        partial.unlink(missing_ok=True)


def run() -> None:
    """Console entry: runs ``main`` and exits with its status."""
    run_main(main)
