"""The ``hydrolab`` command: thin argument parsing over the Python API.

Each sub-command lives in a small module of :mod:`hydrolab.commands` that exposes
``register(subparsers)`` (and optionally ``ORDER``, its place in ``--help``); modules are found
automatically; the module's handler receives the parsed arguments and returns an
exit status. Errors a user can cause (bad files, bad arguments) print one line on stderr and exit
with status 2, with no traceback and no partial output file (outputs are written atomically).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import pkgutil
import sys
import warnings

from hydrolab.errors import HydrolabError, HydrolabWarning


def _command_modules():
    """Every module of :mod:`hydrolab.commands`, sorted by its ``ORDER`` then name."""
    import hydrolab.commands as pkg

    mods = [
        importlib.import_module(f"hydrolab.commands.{info.name}")
        for info in pkgutil.iter_modules(pkg.__path__)
        if not info.name.startswith("_")
    ]
    return sorted(mods, key=lambda m: (getattr(m, "ORDER", 100), m.__name__))


class UsageError(Exception):
    """Raised by the parser instead of printing usage and exiting."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every registered sub-command."""
    parser = _Parser(prog="hydrolab", description=__doc__.splitlines()[0])
    from hydrolab import __version__

    parser.add_argument("--version", action="version", version=f"hydrolab {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for module in _command_modules():
        module.register(sub)
    return parser


@contextlib.contextmanager
def _one_line_warnings():
    """Print hydrolab's own warnings as one ``hydrolab: warning: ...`` line each."""
    with warnings.catch_warnings():
        default = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):
            if issubclass(category, HydrolabWarning):
                print(f"hydrolab: warning: {str(message).replace(chr(10), ' ')}",
                      file=sys.stderr)
            else:
                default(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        yield


def main(argv=None) -> int:
    """Run the command line; return the exit status (0 ok, 1 failure, 2 bad input)."""
    with _one_line_warnings():
        return _main(argv)


def _main(argv) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return 2
        return int(args.func(args) or 0)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (HydrolabError, FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        msg = str(exc).replace("\n", " ")
        if isinstance(exc, OSError) and exc.filename:
            msg = f"{exc.filename}: {exc.strerror}"
        print(f"hydrolab: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hydrolab: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
