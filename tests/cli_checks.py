"""Checks shared by the command-line tests."""

from __future__ import annotations


def assert_clean_error(code, err, *words):
    """Exit 2 with one error line naming the problem, and no traceback."""
    assert code == 2, err
    assert "Traceback" not in err
    lines = [line for line in err.strip().splitlines() if "error" in line]
    assert len(lines) == 1, err
    assert all(w.lower() in lines[0].lower() for w in words), lines[0]


def run_main(main, capsys, argv):
    """(exit code, stdout, stderr) of an app's main(argv) run in this process (argparse's exits too)."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as e:  # argparse errors
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err
