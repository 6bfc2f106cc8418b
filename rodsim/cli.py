"""Command line: ``rodsim run | export | campaign | sweep-torque``.

Every bad input ends with one line on stderr naming the field, its value and
what is allowed, and exit status 2; nothing is written.
"""

from __future__ import annotations

import argparse
import os
import sys

from .params import ConfigError, apply_settings, build_case, load_config

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        self.exit(2, f"rodsim: error: {message}\n")


def _case_from_args(args, transient=False):
    """``(Swimmer, Numerics)`` from the case options.

    ``transient``: the transient itself is an output (``--transient``), so unless
    the user chose ``numerics.rtol`` / ``atol`` they are tightened from the
    steady-state defaults to :data:`rodsim.params.TRANSIENT_TOLERANCES`.
    """
    from .params import TRANSIENT_TOLERANCES

    cfg = {"preset": None, "swimmer": {}, "numerics": {}}
    if args.config:
        cfg = load_config(args.config)
    if args.preset:
        cfg["preset"] = args.preset
    if cfg.get("preset") is None and not args.config:
        cfg["preset"] = "abf"
    settings = list(args.set or [])
    if args.alpha is not None:
        settings.append(f"swimmer.alpha_deg={args.alpha}")
    if args.nodes is not None:
        settings.append(f"numerics.nodes={args.nodes}")
    cfg = apply_settings(cfg, settings)
    if transient and not ({"rtol", "atol"} & set(cfg.get("numerics") or {})):
        cfg.setdefault("numerics", {})
        cfg["numerics"]["rtol"], cfg["numerics"]["atol"] = TRANSIENT_TOLERANCES
    return build_case(cfg)


def _add_case_args(p):
    p.add_argument("--preset", help="abf | salmonella (default abf when no --config)")
    p.add_argument("--config", help="TOML file with [swimmer] and [numerics] tables")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config key (repeatable)")
    p.add_argument("--alpha", type=float, help="helix angle in degrees (same as --set alpha_deg=...)")
    p.add_argument("--nodes", type=int, help="number of nodes (same as --set numerics.nodes=...)")


def _fmt(v, unit=""):
    if v is None:
        return "n/a"
    return f"{v:.6g}{unit}"


def summary_text(res) -> str:
    sw = res.swimmer
    th = res.theory or {}
    lines = [
        f"rodsim run: {sw.mode} swimmer, alpha = {sw.alpha_deg:g} deg, h = {sw.handedness:+d}, L = {sw.L:.4g} m, "
        f"N = {res.nodes} nodes",
        f"  status      {res.status}: {res.message}",
        f"  P = M L/EI  {sw.P:.4g}      chi = zeta_perp omega0 L^4/EI  {res.chi:.4g}",
        f"  {'':12s}{'simulation':>16s}{'first order':>16s}{'closed form':>16s}",
        f"  {'U0 [m/s]':12s}{_fmt(res.U0):>16s}{_fmt(th.get('U0')):>16s}",
        f"  {'U [m/s]':12s}{_fmt(res.U):>16s}",
        f"  {'omega [1/s]':12s}{_fmt(res.omega):>16s}",
        f"  {'delta U':12s}{_fmt(res.delta_U):>16s}{_fmt(th.get('delta_U_first_order')):>16s}"
        f"{_fmt(th.get('delta_U_closed_form')):>16s}",
        f"  {'delta z(L)':12s}{_fmt(res.delta_z_L):>16s}{_fmt(th.get('delta_z_L_first_order')):>16s}"
        f"{_fmt(th.get('delta_z_L_closed_form')):>16s}",
        f"  {'delta x(L)':12s}{_fmt(res.delta_x_L):>16s}{_fmt(th.get('delta_x_L_first_order')):>16s}",
        f"  {'delta y(L)':12s}{_fmt(res.delta_y_L):>16s}{_fmt(th.get('delta_y_L_first_order')):>16s}",
        f"  solver      {res.steps} steps, {res.nfev} residuals, {res.njev} Jacobians, {res.wall_time_s:.3f} s wall",
    ]
    if sw.mode == "motor":
        lines.insert(7, f"  {'omega_head':12s}{_fmt(res.omega_head):>16s}")
    if res.newton:
        lines.append(f"  Newton      |U_ida - U_newton|/U = {res.newton['U_rel_diff']:.2e} ({res.newton['message']})")
    st = res.stability or {}
    if st.get("stable") is not None:
        lines.append(f"  stability   {'stable' if st['stable'] else 'UNSTABLE'}: rightmost eigenvalue "
                     f"{st['growth_rate']:.4g} 1/s, frequency {st['growth_frequency']:.4g} rad/s")
    elif st.get("message"):
        lines.append(f"  stability   {st['message']}")
    return "\n".join(lines)


def cmd_run(args) -> int:
    from . import theory
    from .solve import run

    swimmer, numerics = _case_from_args(args, transient=bool(args.transient))
    if args.export:
        from .export import check_target

        check_target(args.export)
        if not (args.amplify > 0 and args.amplify < float("inf")):
            raise ConfigError("--amplify", args.amplify, "allowed: a finite number > 0")
    res = run(swimmer, numerics, transient_samples=60 if args.transient else 0)
    res.theory = theory.summary(swimmer)
    if args.export and res.x is None:
        print(f"rodsim run: no shape to export ({res.status}: {res.message})", file=sys.stderr)
    elif args.export:
        from .export import export_result

        export_result(res, args.export, amplify=args.amplify, transient=bool(args.transient and res.transient))
    if args.json:
        print(res.to_json())
    else:
        print(summary_text(res))
    return 0 if res.status == "steady" else 1


# subcommands registered by their own modules: (name, module with cli_register)
_SUBCOMMANDS = (
    ("export", "rodsim.export"),
    ("sweep-torque", "rodsim.continuation"),
    ("campaign", "validation.cli"),
)


def main(argv=None) -> int:
    # single-threaded BLAS/OpenMP: SuperLU_MT and OpenBLAS are slower threaded here
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    p = _Parser(prog="rodsim", description="Elastic helical swimmers vs stiff-filament theory")
    sub = p.add_subparsers(dest="cmd")
    pr = sub.add_parser("run", help="one swimmer to its steady state")
    _add_case_args(pr)
    pr.add_argument("--json", action="store_true", help="print one JSON object (SI)")
    pr.add_argument("--export", metavar="DIR", help="write VTK shapes to DIR")
    pr.add_argument("--transient", action="store_true", help="with --export: also the transient time series")
    pr.add_argument("--amplify", type=float, default=1.0, help="displacement amplification in exported shapes")
    handlers = {"run": cmd_run}
    for name, module in _SUBCOMMANDS:
        try:
            mod = __import__(module, fromlist=["cli_register"])
        except ImportError:  # an optional part not installed
            continue
        handlers[name] = mod.cli_register(sub)
    for sp_ in sub.choices.values():
        sp_.error = p.error  # type: ignore[method-assign]
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0].startswith("-") and argv[0] not in ("-h", "--help"):
        argv = ["run"] + argv
    args = p.parse_args(argv)
    try:
        if args.cmd in handlers:
            return handlers[args.cmd](args)
    except ConfigError as e:
        print(f"rodsim: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rodsim: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
