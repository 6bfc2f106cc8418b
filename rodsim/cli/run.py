"""``rodsim run``: one swimmer to its steady state, printed beside the theory (or as one JSON object)."""

from __future__ import annotations

import sys

from .common import add_case_args, case_from_args, check_amplify, guard_output, stdout_to_stderr

NAME = "run"


def register(subparsers):
    """Add ``run`` to ``subparsers``; return its handler ``(args) -> int``."""
    p = subparsers.add_parser(NAME, help="one swimmer to its steady state")
    add_case_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object (SI)")
    p.add_argument("--export", metavar="DIR", help="write VTK shapes to DIR")
    p.add_argument("--transient", action="store_true", help="with --export: also the transient time series")
    p.add_argument("--amplify", type=float, default=1.0, help="displacement amplification in exported shapes")
    p.add_argument("--quiet", action="store_true",
                   help="SUNDIALS' own warning lines counted, one line on stderr instead of each")
    return handle


@guard_output("rodsim run")
def handle(args) -> int:
    """0 for a steady state, 1 otherwise (the status says why); bad input raises ConfigError (status 2);
    an export that cannot be written (disk full, read-only) ends with one line and status 3."""
    from .. import solve, vtu
    from ..atomic import batch
    from ..solverlog import captured, summary

    swimmer, numerics = case_from_args(args, transient=bool(args.transient))
    if args.export:
        vtu.check_target(args.export)
        check_amplify(args.amplify)
    with stdout_to_stderr(args.json):  # --json: stdout carries the one JSON object only
        with captured(args.quiet) as cap:
            res = solve.run(swimmer, numerics, transient_samples=60 if args.transient else 0)
        if cap.kinds:
            print(f"rodsim run: SUNDIALS printed {summary(cap.kinds)}, not shown (--quiet)", file=sys.stderr)
        if args.export and res.x is None:
            print(f"rodsim run: no shape to export ({res.status}: {res.message})", file=sys.stderr)
        elif args.export:
            with batch():  # the export's files replace an earlier export's all together, or not at all
                vtu.export_result(res, args.export, amplify=args.amplify,
                                  transient=bool(args.transient and res.transient))
    print(res.to_json() if args.json else res.summary())
    return 0 if res.success else 1
