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
