"""The course website's builder on small courses, without a browser: order, solutions, never-clobber,
offline (the whole course's site: tests/test_site_browser.py)."""

from pathlib import Path

import nbformat
import pytest

from invpend import site

# the site's MathJax copy comes with the `site` extra (environment.txt pins it)
pytest.importorskip("jupyter_server_mathjax")

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = REPO / "notebooks"


def _mini_course(tmp_path) -> Path:
    nbdir = tmp_path / "notebooks"
    (nbdir / "lab").mkdir(parents=True)
    md = nbformat.v4.new_markdown_cell
    code = nbformat.v4.new_code_cell
    sol = code("answer = 42  # the worked answer", metadata={"tags": ["solution"]})
    out = nbformat.v4.new_output("display_data", data={"text/markdown": "| a | b |\n|---|---|\n| x | sqrt(K_1)*sqrt(K_m)/sqrt(T) |"})
    nbformat.write(nbformat.v4.new_notebook(cells=[md("# 01 · First\n\nSee [the next](02_second.ipynb#top) and "
                                                      "[data](../data/rig/README.md)."), sol,
                                                   code("display(table)", outputs=[out])]), nbdir / "01_first.ipynb")
    nbformat.write(nbformat.v4.new_notebook(cells=[md("# 02 · Second")]), nbdir / "02_second.ipynb")
    nbformat.write(nbformat.v4.new_notebook(cells=[md("# L0 · Lab sheet")]), nbdir / "lab" / "L0_sheet.ipynb")
    (nbdir / "README.md").write_text("# Guide\n\nStart with [01](01_first.ipynb).\n", encoding="utf-8")
    return nbdir


def test_course_pages_are_in_course_order():
    pages = site.course_pages(NOTEBOOKS)
    lessons = [p.source for p in pages if p.section == "Lessons"]
    assert lessons == sorted(lessons) and lessons[0].startswith("00_")
    assert [p.section for p in pages] == sorted([p.section for p in pages], key=["Lessons", "Lab", "Lecturers"].index)
    assert pages[-1].source == "README.md" and "14_replication_report.ipynb" in lessons


def test_public_build_leaves_solutions_out_and_lecturer_build_keeps_them(tmp_path):
    nbdir = _mini_course(tmp_path)
    public = site.build_site(tmp_path / "public", nbdir)
    site.build_site(tmp_path / "lecturer", nbdir, lecturer=True)
    assert [p.name for p in public] == ["index.html", "01_first.html", "02_second.html", "L0_sheet.html",
                                        "lecturers_guide.html"]
    first = (tmp_path / "public" / "01_first.html").read_text(encoding="utf-8")
    assert "the worked answer" not in first
    assert "the worked answer" in (tmp_path / "lecturer" / "01_first.html").read_text(encoding="utf-8")
    assert "launch in Binder" in first and site.binder_url("01_first.ipynb") in first.replace("&amp;", "&")
    # links: to a page of the site, and to a file of the repository that is not a page
    assert 'href="02_second.html#top"' in first
    assert f"https://github.com/{site.BINDER_REPOSITORY}/blob/HEAD/data/rig/README.md" in first
    guide = (tmp_path / "public" / "lecturers_guide.html").read_text(encoding="utf-8")
    assert 'href="01_first.html"' in guide
    # a product of SymPy's repr is not read as Markdown emphasis
    assert "<em>" not in first and "sqrt(K_1)*sqrt(K_m)" in first.replace("\\*", "*")


def test_the_offline_check_sees_a_cdn(tmp_path):
    nbdir = _mini_course(tmp_path)
    nb = nbformat.read(nbdir / "02_second.ipynb", as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell("x", outputs=[nbformat.v4.new_output(
        "display_data", data={"text/html": '<script src="https://cdn.example.org/x.js"></script>'})]))
    nbformat.write(nb, nbdir / "02_second.ipynb")
    site.build_site(tmp_path / "s", nbdir)
    assert "https://cdn.example.org/x.js" in (tmp_path / "s" / "02_second.html").read_text(encoding="utf-8")


def test_never_overwrites_a_folder_it_did_not_build(tmp_path):
    nbdir = _mini_course(tmp_path)
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    with pytest.raises(FileExistsError, match="holds no site built by invpend"):
        site.build_site(tmp_path / "mine", nbdir)
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep me"
    site.build_site(tmp_path / "s", nbdir)
    site.build_site(tmp_path / "s", nbdir)  # its own earlier build is replaced
    with pytest.raises(FileNotFoundError, match="does not exist"):
        site.build_site(tmp_path / "t", tmp_path / "nowhere")


def test_cli_site(tmp_path, capsys):
    from invpend.__main__ import main

    nbdir = _mini_course(tmp_path)
    assert main(["site", str(tmp_path / "s"), "--notebooks", str(nbdir)]) == 0
    assert "5 pages" in capsys.readouterr().out
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "x").write_text("x")
    assert main(["site", str(tmp_path / "other"), "--notebooks", str(nbdir)]) == 2
    assert "holds no site built by invpend" in capsys.readouterr().err
