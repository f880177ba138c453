"""The ``icr`` command line: parse, call the library, print, write files; no algorithm here.

One module per command. ``regions`` and ``check`` are the core's and never import ``sim``;
``validate``, ``run``, ``study`` and ``batch`` are physics commands (:mod:`.physics_options`).
"""

from __future__ import annotations

import argparse
import os
import sys

from ..errors import IcrError
from . import (
    batch_command,
    check_command,
    regions_command,
    run_command,
    study_command,
    validate_command,
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="icr", description="Independent contact regions for frictionless grasps."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    commands = (
        regions_command,
        check_command,
        validate_command,
        run_command,
        study_command,
        batch_command,
    )
    for command in commands:
        command.add_parser(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = args.func(args)
        sys.stdout.flush()  # a reader gone away is found here, not by Python at exit
        return code
    except IcrError as exc:
        print(f"icr: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # what reads the output stopped (| head): stop quietly, as Unix
        # tools do, and keep Python from complaining when it flushes stdout at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE
    except OSError as exc:
        print(
            f"icr: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr
        )
        return 2
    except KeyboardInterrupt:
        print("icr: interrupted", file=sys.stderr)
        return 130
