"""The call path of one case through ``rodsim.run``, at the scale of modules: how often it re-enters one.

Traces one run with :func:`sys.setprofile` and keeps, for every rodsim function, its *first* call
and who made it: the tree of first calls, walked in the order the calls happened, is the path one
case takes through the code (a function already passed is not walked again, so loops such as IDA's
residual callbacks count once). Consecutive functions of one module are one *stay*; the path is the
sequence of stays. Control flow only: reading a property (``Swimmer.L``), an operator of a value
type (``Jet.__mul__``) and a module's import-time code are data access, not a call on the path, and
are left out with what they call (``--all-calls`` keeps them); constructors are calls; a comprehension is
part of the function it is written in, what it calls is walked (``--frames``: counted as a call, the former
rule). Printed:

* ``stays``, ``modules`` (distinct);
* ``re-entries``: stays in a module the path had already left (``stays - modules``);
* ``climbs``: moves from a module to one on a higher floor of the import graph (a module's floor is
  one above the highest module it imports; ``scripts/check_imports.py``'s graph);
* with ``--list``, the stays in order (module, floor, the functions entered).

Usage::

    python scripts/call_path.py [--preset abf] [--set key=value ...] [--no-theory] [--list] [--all-calls] [--frames]
                                [--root CHECKOUT]

The default case is ``rodsim run`` of the abf preset (default numerics, theory attached). ``--root``
traces another checkout's rodsim (e.g. an older commit, ``git worktree add /tmp/old <commit>``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import check_imports  # noqa: E402

ROOT = check_imports.ROOT


def _set_root(checkout: Path) -> None:
    """Trace (and take the import graph of) the rodsim of ``checkout``."""
    global ROOT
    ROOT = checkout.resolve() / "rodsim"
    check_imports.ROOT = ROOT
    sys.path.insert(0, str(checkout.resolve()))


def floors() -> dict[str, int]:
    """Floor of each module: 1 + the highest floor among the rodsim modules it imports (1 for none)."""
    mods = check_imports.modules()
    graph, _ = check_imports.edges(mods)
    memo: dict[str, int] = {}

    def floor(m):
        if m not in memo:
            memo[m] = 0  # a cycle would be reported by check_imports; here it just stops the recursion
            memo[m] = 1 + max((floor(t) for t in graph[m] if t in graph and t != m), default=0)
        return memo[m]

    return {m: floor(m) for m in graph}


def module_of(filename: str) -> str | None:
    p = Path(filename)
    try:
        return check_imports.module_name(p.resolve())
    except ValueError:
        return None


def trace(fn):
    """Run ``fn()`` under the profiler: the first call of every rodsim function, ``[(module, name, parent)]``."""
    first: dict = {}
    order: list = []
    stack: list = []  # the rodsim functions on the current call stack (keys), innermost last
    own: dict = {}

    def key_of(code):
        k = (code.co_filename, code.co_firstlineno, code.co_name)
        if k not in own:
            m = module_of(code.co_filename) if code.co_filename.startswith(str(ROOT)) else None
            own[k] = m
        return k, own[k]

    def prof(frame, event, arg):
        if event == "call":
            k, m = key_of(frame.f_code)
            if m is None:
                return
            if k not in first:
                first[k] = len(order)
                order.append((m, frame.f_code.co_qualname, stack[-1] if stack else None, k))
            stack.append(k)
        elif event == "return":
            k, m = key_of(frame.f_code)
            if m is not None and stack and stack[-1] == k:
                stack.pop()

    sys.setprofile(prof)
    try:
        fn()
    finally:
        sys.setprofile(None)
    return order


#: special methods that do a call's work (a constructor, a callable object): on the path
CALLS = {"__init__", "__new__", "__post_init__", "__call__", "__enter__", "__exit__"}


def is_data_access(module: str, qualname: str) -> bool:
    """A property read, an operator of a value type (a special method other than :data:`CALLS`), or a
    module's import-time code."""
    import importlib
    import inspect

    leaf = qualname.rsplit(".", 1)[-1]
    if leaf == "<module>" or (leaf.startswith("__") and leaf.endswith("__") and leaf not in CALLS):
        return True
    parts = qualname.split(".")
    if len(parts) < 2 or "<locals>" in parts:
        return False
    try:
        obj = importlib.import_module(module)
        for p in parts[:-1]:
            obj = getattr(obj, p)
        attr = inspect.getattr_static(obj, parts[-1])
    except (AttributeError, ImportError):
        return False
    import functools

    return isinstance(attr, (property, functools.cached_property))


#: the code objects of comprehensions: expressions of the function they are written in, not calls
COMPREHENSIONS = {"<listcomp>", "<dictcomp>", "<setcomp>", "<genexpr>"}


def stays(order, all_calls: bool = False, frames: bool = False):
    """The preorder walk of the first-call tree, merged into stays ``[(module, [functions])]``.

    A comprehension is part of the function it is written in (the interpreter may run it in a frame of
    its own: CPython 3.11 does for all four kinds, 3.12 inlines three, PEP 709): not a call, but what it
    calls is. ``frames``: count it as a call, as before this was fixed (the figures then depend on the
    interpreter and on the syntax: a loop and a list comprehension doing the same gave different counts).
    """
    children: dict = {}
    roots = []
    for m, name, parent, k in order:
        (children.setdefault(parent, []) if parent is not None else roots).append((m, name, k))
    seq = []

    def walk(node):
        m, name, k = node
        if not all_calls and is_data_access(m, name):
            return  # and what it called: a property's own calls are data access too
        if not frames and name.rsplit(".", 1)[-1] in COMPREHENSIONS:
            for c in children.get(k, ()):
                walk(c)
            return
        if seq and seq[-1][0] == m:
            seq[-1][1].append(name)
        else:
            seq.append((m, [name]))
        for c in children.get(k, ()):
            walk(c)

    for r in roots:
        walk(r)
    return seq


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="abf")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--no-theory", action="store_true")
    ap.add_argument("--list", action="store_true")
    ap.add_argument("--all-calls", action="store_true", help="count property reads and operators as calls too")
    ap.add_argument("--frames", action="store_true",
                    help="count comprehensions as calls (the rule before the fix; depends on the interpreter)")
    ap.add_argument("--root", type=Path, default=None, help="the checkout whose rodsim is traced")
    a = ap.parse_args(argv)
    if a.root is not None:
        _set_root(a.root)
    else:
        sys.path.insert(0, str(HERE.parent))

    import rodsim
    from rodsim.config import apply_settings, build_case

    cfg = apply_settings({"preset": a.preset}, a.set)
    sw, nu = build_case(cfg)
    order = trace(lambda: rodsim.run(sw, nu, theory=not a.no_theory))
    # the path of one case starts where rodsim.run (rodsim/solve.py) does
    start = next(i for i, (m, name, _, _) in enumerate(order) if name == "run" and m == "rodsim.solve")
    seq = stays(order[start:], a.all_calls, a.frames)
    fl = floors()
    mods = [m for m, _ in seq]
    climbs = sum(1 for x, y in zip(mods, mods[1:]) if fl.get(y, 0) > fl.get(x, 0))
    print(f"call path of rodsim.run ({a.preset}{' ' + ' '.join(a.set) if a.set else ''}"
          f"{', no theory' if a.no_theory else ''}{', all calls' if a.all_calls else ''}"
          f"{', comprehensions as calls' if a.frames else ''}): "
          f"{len(seq)} stays in {len(set(mods))} modules, "
          f"{len(seq) - len(set(mods))} re-entries, {climbs} climbs to a higher floor, "
          f"{sum(len(f) for _, f in seq)} functions")
    again = {}
    for m in mods:
        again[m] = again.get(m, -1) + 1
    worst = sorted(((n, m) for m, n in again.items() if n), reverse=True)
    print("re-entries by module: " + ", ".join(f"{m.removeprefix('rodsim.')} {n}" for n, m in worst))
    if a.list:
        seen = set()
        for i, (m, fns) in enumerate(seq, 1):
            again = " (again)" if m in seen else ""
            seen.add(m)
            shown = ", ".join(fns[:6]) + (f", ... ({len(fns)})" if len(fns) > 6 else "")
            print(f"{i:4d}. floor {fl.get(m, 0):2d}  {m}{again}: {shown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
