"""apps/sipcc_sweep.py (sipcc-sweep, make table2): the Table II sweep's table, summary, figure, bad flags.

One tiny sweep (2 angles x 1 gap x LSO at 3 mm geometry, about 15 s) serves the checks.
"""

from __future__ import annotations

import contextlib
import io
import json

import pytest

from apps import sipcc_sweep

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def sweep(grasp_cache, tmp_path_factory):
    """(exit code, stdout, summary dict, out dir, figure path) of a 2-run LSO sweep at 3 mm."""
    out = tmp_path_factory.mktemp("sweep")
    argv = ["--angles", "0", "180", "--gaps", "0.005", "--modes", "LSO", "--cloud-res", "3e-3",
            "--sdf-res", "3e-3", "--out-dir", str(out / "runs"), "--summary", str(out / "s.json"),
            "--figure", str(out / "fig.png")]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = sipcc_sweep.main(argv)
    return code, buf.getvalue(), json.loads((out / "s.json").read_text()), out / "runs", out / "fig.png"


def test_paper_rows_are_table_two():
    """The committed paper rows are Table II's LSO and MVO, with every column."""
    paper = sipcc_sweep.load_paper()
    assert set(paper) == {"LSO", "MVO"}
    assert all(set(row) == set(sipcc_sweep.COLUMNS) for row in paper.values())
    assert paper["LSO"]["time_median_s"] == 39.99 and paper["MVO"]["success_rate_pct"] == 78.75


def test_table_prints_ours_beside_the_paper(sweep):
    """The printed table has Table II's columns, our LSO line and the paper's under it."""
    code, stdout, _, _, _ = sweep
    assert code in (0, 1)
    assert "time mean / std / median (s)" in stdout and "success" in stdout
    lines = stdout.splitlines()
    ours = next(i for i, x in enumerate(lines) if x.startswith("LSO "))
    assert lines[ours + 1].lstrip().startswith("paper LSO")
    assert "39.99" in lines[ours + 1] and "89.17 %" in lines[ours + 1]


def test_summary_has_the_documented_fields(sweep):
    """Summary: grid, per-mode table (ours and paper, Table II's columns), one run per grid point."""
    _, _, summary, runs_dir, fig = sweep
    assert summary["grid"]["angles_deg"] == [0.0, 180.0] and summary["grid"]["gaps_m"] == [0.005]
    assert summary["modes"] == {"LSO": {"oracle": "LSO", "restarts": 0}}
    ours = summary["table"]["LSO"]["ours"]
    assert set(sipcc_sweep.COLUMNS) <= set(ours)
    assert ours["n_runs"] == 2 and summary["table"]["LSO"]["paper"]["success_rate_pct"] == 89.17
    runs = summary["runs"]
    grid = [(r["mode"], r["angle_deg"], r["gap_m"]) for r in runs]
    assert grid == [("LSO", 0.0, 0.005), ("LSO", 180.0, 0.005)]
    for r in runs:
        assert r["check"] in ("pass", "FAIL") and r["success"] == (r["converged"] and r["check"] == "pass")
        assert (runs_dir / "LSO_a{:g}_g5mm.json".format(r["angle_deg"])).is_file()
    assert ours["success_rate_pct"] == pytest.approx(50.0 * sum(r["success"] for r in runs))
    assert summary["figure"] == str(fig)


def test_figure_is_a_png(sweep):
    """--figure writes a PNG."""
    fig = sweep[4]
    assert fig.read_bytes()[:8] == PNG_MAGIC


@pytest.mark.parametrize(
    "argv, word",
    [
        (["--modes", "XYZ"], "--modes"),
        (["--gaps", "-1"], "--gaps"),
        (["--angles", "abc"], "--angles"),
        (["--cloud-res", "0"], "--cloud-res"),
        (["--figure", "x.jpg"], "--figure"),
        (["--summary", "/"], "--summary"),
    ],
)
def test_bad_flags_exit_2_with_one_line(argv, word, capsys, tmp_path):
    """A bad flag exits 2 before any run, with one stderr line naming it."""
    try:
        code = sipcc_sweep.main([*argv, "--out-dir", str(tmp_path / "runs")])
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "error:" in err[0] and word in err[0], err


@pytest.mark.parametrize(
    "flag, value, expected",
    [
        ("--gaps", "0.31", "a gap in m from 0 to 0.3"),
        ("--gaps", "x", "a gap in m from 0 to 0.3"),
        ("--angles", "nan", "a finite angle in degrees"),
        ("--cloud-res", "inf", "a finite number > 0"),
        ("--sdf-res", "-1e-3", "a finite number > 0"),
    ],
)
def test_bad_numbers_say_what_is_expected(flag, value, expected, capsys, tmp_path):
    """A number flag given a non-number, a non-finite or an out-of-range value says what it accepts."""
    with pytest.raises(SystemExit) as e:
        sipcc_sweep.main([f"{flag}={value}", "--out-dir", str(tmp_path / "runs")])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and flag in err and f"expected {expected}, got {value!r}" in err, err


def _row(success: bool, held) -> dict:
    return {"mode": "LSO", "status": "converged" if success else "max_iterations", "converged": success,
            "success": success, "held": held, "time_s": 1.0, "penetration_m": 0.0,
            "complementarity_gap": 0.0, "balance_residual": 0.0}


def test_hold_column_is_the_share_of_all_runs_that_held():
    """With hold verdicts the table gains a hold column: held runs over all runs (3 of 5: 60 %, the run
    that did not converge counts as not held); without any verdict neither figure nor column appears."""
    runs = [_row(True, True), _row(True, True), _row(True, False), _row(False, None), _row(True, True)]
    figures = sipcc_sweep.mode_figures(runs)
    assert figures["n_held"] == 3 and figures["n_hold_checked"] == 4
    assert figures[sipcc_sweep.HOLD_COLUMN] == pytest.approx(60.0)
    text = sipcc_sweep.format_table({"LSO": figures}, sipcc_sweep.load_paper())
    header, _, ours, paper = text.splitlines()
    assert header.split()[-1] == "hold" and ours.endswith("60.00 %") and paper.rstrip().endswith("-")
    plain = sipcc_sweep.mode_figures([_row(True, None)])
    assert plain[sipcc_sweep.HOLD_COLUMN] is None
    assert "hold" not in sipcc_sweep.format_table({"LSO": plain}, {}).splitlines()[0]


def test_run_one_records_the_hold_verdict(grasp_cache, tmp_path):
    """A converged run is handed to the hold check once, after its solve: its row and JSON carry the
    verdict, and success stays the solver's test and the checker's."""
    calls = []
    run = {"feed_forward": True, "settle": {"passed": False}, "pushes": [{"passed": True}, {"passed": False}]}
    report = {"held": False, "engines": {"drake": {"judged_feed_forward": True, "runs": [run]}}}

    def hold(case):
        assert case["start"] == "circle:0:0.005"

        def verify(result):
            calls.append(result.converged)
            return False, report
        return verify

    row = sipcc_sweep.run_one("LSO", 0.0, 0.005, tmp_path, checker=sipcc_sweep._load_checker(),
                              cloud_res=3e-3, sdf_res=3e-3, hold=hold)
    assert calls == ([True] if row["converged"] else [])
    if row["converged"]:
        assert row["held"] is False and row["holds"] == {"drake": False}
        assert row["pushes_passed"] == {"drake": [1, 2]}
        assert json.loads((tmp_path / "LSO_a0_g5mm.json").read_text())["hold"] == report
        assert row["success"] == (row["check"] == "pass")
    else:
        assert row["held"] is None


def test_hold_flags_parse():
    """--hold-check, --hold-engine and --hold-push are accepted (default: no hold check, drake)."""
    args = sipcc_sweep.build_parser().parse_args(["--hold-check", "--hold-engine", "mujoco", "--hold-push"])
    assert args.hold_check and args.hold_engine == "mujoco" and args.hold_push
    assert not sipcc_sweep.build_parser().parse_args([]).hold_check


def test_merge_builds_one_table_from_several_summaries(tmp_path):
    """--merge solves nothing: the runs of two summaries (modes run apart) give one table, summary and
    figure; a later file's run of the same start replaces the earlier one's."""
    def summary(path, rows):
        path.write_text(json.dumps({"grid": {"cloud_res": None, "sdf_res": None, "hold_check": None},
                                    "runs": rows}))
        return str(path)

    def row(mode, angle, success):
        return {**_row(success, None), "mode": mode, "angle_deg": angle, "gap_m": 0.025}

    first = summary(tmp_path / "a.json", [row("LSO", 0.0, False), row("LSO", 15.0, True)])
    second = summary(tmp_path / "b.json", [row("MVO", 0.0, False), row("LSO", 0.0, True)])
    out, fig = tmp_path / "merged.json", tmp_path / "merged.png"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = sipcc_sweep.main(["--merge", first, second, "--summary", str(out), "--figure", str(fig)])
    merged = json.loads(out.read_text())
    assert code == 1  # the MVO run failed
    assert merged["grid"]["modes"] == ["LSO", "MVO"] and merged["grid"]["angles_deg"] == [0.0, 15.0]
    assert merged["table"]["LSO"]["ours"]["n_success"] == 2 and merged["table"]["LSO"]["ours"]["n_runs"] == 2
    assert merged["table"]["MVO"]["ours"]["n_success"] == 0
    assert merged["grid"]["merged_from"] == [first, second]
    assert fig.read_bytes()[:8] == PNG_MAGIC
    assert "paper LSO" in buf.getvalue() and "paper MVO" in buf.getvalue()


def test_merge_of_a_file_that_is_no_summary_exits_2(tmp_path, capsys):
    """--merge of a JSON file without sweep runs exits 2 with one line naming it."""
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"runs": [{"mode": "XYZ"}]}))
    code = sipcc_sweep.main(["--merge", str(bad), "--summary", str(tmp_path / "s.json"), "--no-figure"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--merge" in err[0] and str(bad) in err[0], err


def test_success_by_gap_is_per_mode_and_ring():
    """success_by_gap gives each mode's success rate per gap ring (mm), so a fall with distance shows."""
    runs = [{**_row(ok, None), "mode": mode, "angle_deg": 0.0, "gap_m": gap}
            for mode, gap, ok in (("MVO", 0.005, True), ("MVO", 0.005, True), ("MVO", 0.065, False),
                                  ("MVO", 0.065, True), ("LSO", 0.065, True))]
    assert sipcc_sweep.success_by_gap(runs) == {"MVO": {"5": 100.0, "65": 50.0}, "LSO": {"65": 100.0}}
