"""The package's structure as documented: the import graph is clean and docs/architecture.md is its map.

``scripts/check_imports.py`` reads every import of ``rodsim/**/*.py``; the module map of
docs/architecture.md must name every module on a row and, per row, exactly what its modules
import (regenerate the column with ``python scripts/check_imports.py --architecture --write``).
"""

from __future__ import annotations

import pytest

from conftest import load_script

@pytest.fixture(scope="module")
def check_imports():
    return load_script("check_imports.py", "rodsim_check_imports")


def test_import_graph_is_clean(check_imports, capsys):
    """No import cycle, no library module importing the CLI or argparse."""
    assert check_imports.main([]) == 0, capsys.readouterr().out


def test_architecture_module_map_is_the_import_graph(check_imports):
    """Every module is on a row of the module map, and each row's imports column is its real imports."""
    problems = check_imports.architecture()
    assert problems == [], "\n".join(problems)


def test_a_stale_row_is_caught(check_imports, tmp_path, monkeypatch):
    """The check is not vacuous: a row that misses an import, and a module on no row, are reported."""
    doc = check_imports.ARCHITECTURE.read_text(encoding="utf-8")
    stale = doc.replace("| `rod/layout.py` |", "| `rod/ghost.py` |", 1)
    lines = [ln for ln in stale.split("\n") if not ln.startswith("| `jacobian.py` |")]
    f = tmp_path / "architecture.md"
    f.write_text("\n".join(lines), encoding="utf-8")
    monkeypatch.setattr(check_imports, "ARCHITECTURE", f)
    problems = check_imports.architecture()
    assert any("rod/ghost.py" in p for p in problems)
    assert any("rodsim.jacobian is on no row" in p for p in problems)


def test_cli_text_is_generated_from_the_code(capsys):
    """``rodsim --version`` answers (argparse's convention) and ``rodsim campaign --help`` lists every
    built-in campaign of the registry (rodsim/campaign/campaigns/*.toml)."""
    import rodsim
    import rodsim.cli as cli
    from rodsim.campaign.definition import builtin_campaigns

    with pytest.raises(SystemExit) as e:
        cli.main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"rodsim {rodsim.__version__}"
    with pytest.raises(SystemExit) as e:
        cli.main(["campaign", "--help"])
    text = " ".join(capsys.readouterr().out.split()).replace("- ", "-")  # argparse wraps at hyphens
    names = builtin_campaigns()
    assert e.value.code == 0 and {"stiffness-fine", "hydrodynamics", "motion"} <= set(names)
    assert f"built-in campaign ({', '.join(names)})" in text


def test_no_runtime_module_over_700_lines(check_imports):
    """Every module the command line can reach (imports at module level or inside functions) stays under
    700 lines; the free-function reference of SBT (rodsim/hydro/sbt_reference.py, tests and scripts only)
    is not among them."""
    mods = check_imports.modules()
    graph, _ = check_imports.edges(mods)
    seen, todo = set(), ["rodsim.cli", "rodsim"]
    while todo:
        m = todo.pop()
        if m in seen or m not in graph:
            continue
        seen.add(m)
        todo.extend(graph[m])
    assert "rodsim.hydro.sbt_reference" not in seen and "rodsim.solve" in seen and "rodsim.hydro.sbt" in seen
    long = {m: n for m in seen if (n := len(mods[m].read_text(encoding="utf-8").splitlines())) > 700}
    assert long == {}, long
