"""scripts/mutation_check.py's entries still apply (issue 25): a target that moved is caught here, in the fast suite.

The check itself runs in seconds (it reads files); running the mutations is the documented check of
docs/mutation.md (about 6 minutes).
"""

from conftest import load_script

MC = load_script("mutation_check.py", "mutation_check")


def test_every_mutation_target_and_named_test_exists():
    """Each snippet occurs exactly once in its file and each named test file and test function exists."""
    assert MC.check_targets(MC.MUTATIONS) == []
    ids = [m.id for m in MC.MUTATIONS]
    assert len(ids) == len(set(ids)) and len(ids) >= 25


def test_a_target_that_moved_fails_loudly(monkeypatch, capsys):
    """A snippet no longer in the code and a test that no longer exists are each reported, and the script exits 2
    before running anything (also under --list)."""
    m = MC.MUTATIONS[0]
    gone = MC.Mutation("gone", m.file, m.snippet + " # not in the code", m.replacement,
                       (MC.T + "test_rod.py::test_no_such_test", MC.T + "test_no_such_file.py"), "moved")
    problems = MC.check_targets([gone])
    assert len(problems) == 3
    assert "NOT APPLICABLE" in problems[0] and "snippet found 0 times" in problems[0]
    assert "no test_no_such_test in tests/test_rod.py" in problems[1] and "no file tests/test_no_such_file.py" in problems[2]
    monkeypatch.setattr(MC, "MUTATIONS", [gone])
    for argv in ([], ["--list"]):
        assert MC.main(argv) == 2
        assert "no longer apply" in capsys.readouterr().err
