"""heli_cosim.interfaces: docs/interfaces.md's variable tables are the FMUs' own."""

from pathlib import Path

from heli_cosim.fmu import FmuFile
from heli_cosim.interfaces import INFO_COLUMNS, main, markdown_table, render_page, variable_rows

PAGE = Path(__file__).resolve().parent.parent / "docs" / "interfaces.md"


def test_the_committed_page_is_current(fmus):
    """Every built FMU's table on the page is what its modelDescription gives
    (regenerate with ``python3 -m heli_cosim.interfaces``)."""
    text = PAGE.read_text(encoding="utf-8")
    assert render_page(text, dict(fmus.items())) == text


def test_an_fmu_without_a_table_gets_a_section(fmus):
    text = render_page("# Interfaces\n", {"HeliSignals": fmus["HeliSignals"]})
    assert "## HeliSignals.fmu (FMI 2.0 CS" in text and "| `d_yaw_rise_time` | parameter |" in text
    assert render_page(text, {"HeliSignals": fmus["HeliSignals"]}) == text  # the second pass replaces it


def test_the_rows_are_what_info_prints(fmus, capsys):
    from heli_cosim.cli import main as cli_main
    assert cli_main(["info", str(fmus["HeliPlant"])]) == 0
    printed = capsys.readouterr().out.splitlines()
    with FmuFile(fmus["HeliPlant"], "HeliPlant") as f:
        rows = variable_rows(f)
    assert printed[2].split()[:2] == list(INFO_COLUMNS[:2])
    assert [line.split()[0] for line in printed[4:]] == [r[0] for r in rows]
    table = markdown_table(rows).splitlines()
    assert len(table) == len(rows) + 2 and table[2].startswith("| `Vp` | input | Real | `0` | V |")


def test_check_says_when_the_page_is_stale(fmus, tmp_path):
    page = tmp_path / "interfaces.md"
    page.write_text("# Interfaces\n", encoding="utf-8")
    build = str(Path(fmus["HeliPlant"]).parent)
    assert main(["--build-dir", build, "--page", str(page), "--check"]) == 1
    assert main(["--build-dir", build, "--page", str(page)]) == 0
    assert main(["--build-dir", build, "--page", str(page), "--check"]) == 0
