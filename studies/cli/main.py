"""Entry point of ``shell-adhesion``.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``, which adds its parser(s) and sets ``func`` to a callable
taking the parsed namespace and returning an exit code. The library does the work;
the CLI parses, reports, and turns our own errors into one-line messages.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

# One BLAS thread per process, set before numpy loads OpenBLAS: the linear algebra here is
# small (sparse factorizations, Lanczos on a few vectors), where OpenBLAS's threads cost
# more than they give -- on a loaded 2-core machine a 20x20 eigen-solve inside ARPACK took
# 0.1 s with two threads -- and sweeps already use one process per core. A value the
# user set wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from adhesion_common.errors import ConvergenceError, ShellAdhesionError  # noqa: E402

#: exit codes of every subcommand
EXIT_DONE, EXIT_BAD_INPUT, EXIT_NOT_CONVERGED = 0, 2, 3

#: modules that contribute subcommands, in help order
SUBCOMMAND_MODULES = (
    "studies.cli.relax",
    "studies.cli.sweep",
    "studies.cli.fem",
    "studies.cli.compare",
    "studies.cli.bench",
    "studies.cli.reproduce",
)


def package_version() -> str:
    """The installed distribution's version (package metadata), or "unknown" when the
    package runs from a source tree that was never installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("shell-adhesion")
    except PackageNotFoundError:
        return "unknown (not installed)"


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (exit 2), like every other refusal."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {' '.join(message.split())}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="shell-adhesion",
        description="Elastic spherical shells adhering to a rigid substrate.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue  # subcommand not built yet in this checkout
            raise
        module.register(sub)
    return parser


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ConvergenceError as exc:
        print(f"shell-adhesion {args.command}: not converged: {_one_line(exc)}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    except ShellAdhesionError as exc:
        print(f"shell-adhesion {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"shell-adhesion {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
