"""The course website: one static site of the whole course, built from the stored outputs.

``python -m invpend site OUT [--notebooks DIR] [--lecturer]`` turns every notebook under
``notebooks/`` (lessons in order, then the lab sheets) and the lecturer's guide
``notebooks/README.md`` into HTML pages under ``OUT``, with a navigation in course order and a
"launch in Binder" link on every page. Nothing is executed: the pages show the outputs committed
with the notebooks.

Offline by construction: the pages load nothing from another host.

- Math is typeset in the browser by a copy of MathJax 2.7 (with its STIX web fonts) that ships on
  PyPI (``jupyter-server-mathjax``) and is copied into ``OUT/_static/mathjax/``.
- Figures are embedded as data URIs; the animation's player buttons, which matplotlib draws with
  Font Awesome icons from a CDN, get text labels instead.
- The pole explorer (ipywidgets) is shown in its stored state: its sliders as disabled range inputs
  at their stored values and the plot it drew (the live explorer needs a kernel: launch in Binder).
- Markdown that code prints (the replication report's tables) is protected from Markdown emphasis:
  an ``*`` between two word characters (SymPy's product, ``sqrt(K_1)*sqrt(K_m)``) is escaped.

The public build leaves the solutions out (cells tagged ``solution``, and the stored outputs of
exercise cells, as in the student version: :func:`invpend.student.student_notebook`); a lecturer
build (``--lecturer``) keeps everything.
"""

from __future__ import annotations

import dataclasses
import html
import json
import os
import re
import shutil
import time
from pathlib import Path, PurePosixPath
from urllib.parse import quote, urlsplit

__all__ = ["BINDER_REPOSITORY", "Page", "course_pages", "build_site", "binder_url"]

#: The course's public repository (GitHub ``owner/name``), for Binder and source links.
BINDER_REPOSITORY = "invpend/invpend"
#: The file written into every built site; a folder without it is never overwritten.
MARKER = ".invpend-site"
GUIDE = "README.md"

_FA_ICONS = {  # matplotlib's animation player: Font Awesome icon -> text label
    "fa fa-minus": "&minus;", "fa fa-fast-backward": "|&#9664;&#9664;", "fa fa-step-backward": "|&#9664;",
    "fa fa-play fa-flip-horizontal": "&#9664;", "fa fa-pause": "||", "fa fa-play": "&#9654;",
    "fa fa-step-forward": "&#9654;|", "fa fa-fast-forward": "&#9654;&#9654;|", "fa fa-plus": "+",
}
_FA_LINK = re.compile(r"<link[^>]*font-awesome[^>]*>", re.IGNORECASE)
_FA_ICON = re.compile(r'<i class="(fa [^"]*)"></i>')
_PRODUCT_STAR = re.compile(r"(?<=[\w)\]])\*(?=[\w(])")
_HREF = re.compile(r'(<a\s[^>]*?href=")([^"]*)(")', re.IGNORECASE)
_TITLE = re.compile(r"^#\s+(.+)$", re.MULTILINE)


@dataclasses.dataclass(frozen=True)
class Page:
    """One page of the site: its source (relative to the notebooks folder), title and section."""

    source: str
    title: str
    section: str

    @property
    def href(self) -> str:
        """The page's path in the site, relative to the site's root."""
        if self.source == GUIDE:
            return "lecturers_guide.html"
        return str(PurePosixPath(self.source).with_suffix(".html"))


def binder_url(source: str, repository: str = BINDER_REPOSITORY) -> str:
    """The Binder launch address that opens ``notebooks/<source>`` in JupyterLab."""
    return f"https://mybinder.org/v2/gh/{repository}/HEAD?urlpath=" + quote(f"lab/tree/notebooks/{source}", safe="")


def _title(text: str, fallback: str) -> str:
    match = _TITLE.search(text)
    return re.sub(r"[*_`]", "", match.group(1)).strip() if match else fallback


def course_pages(notebooks_dir) -> list[Page]:
    """The pages in course order: lessons ``NN_*.ipynb``, lab sheets ``lab/*.ipynb``, the guide."""
    import nbformat

    root = Path(notebooks_dir)
    if not root.is_dir():
        raise FileNotFoundError(f"notebooks folder {root} does not exist")
    pages = []
    for section, pattern in (("Lessons", "[0-9][0-9]_*.ipynb"), ("Lab", "lab/*.ipynb")):
        for path in sorted(root.glob(pattern)):
            nb = nbformat.read(path, as_version=4)
            first = next((c.source for c in nb.cells if c.cell_type == "markdown"), "")
            pages.append(Page(path.relative_to(root).as_posix(), _title(first, path.stem), section))
    if not pages:
        raise FileNotFoundError(f"no notebooks NN_*.ipynb in {root}")
    if (root / GUIDE).is_file():
        pages.append(Page(GUIDE, "Lecturer's guide", "Lecturers"))
    return pages


# -- outputs a static page cannot show as stored ------------------------------------------------

def _static_widget(model_id: str, state: dict) -> str:
    """HTML for an ipywidgets view in its stored state (no JavaScript needed)."""
    model = state.get(model_id)
    if model is None:
        return '<p class="widget-missing">(interactive widget: launch in Binder to use it)</p>'
    s = model.get("state", {})
    name = model.get("model_name", "")
    if name in ("VBoxModel", "HBoxModel", "BoxModel"):
        kids = "".join(_static_widget(c.removeprefix("IPY_MODEL_"), state) for c in s.get("children", []))
        return f'<div class="widget-box {name[:-5].lower()}">{kids}</div>'
    if name in ("FloatSliderModel", "IntSliderModel"):
        label = html.escape(str(s.get("description", "")))
        v, lo, hi, step = (s.get(k) for k in ("value", "min", "max", "step"))
        return (f'<div class="widget-slider"><label>{label}<input type="range" disabled min="{lo}" '
                f'max="{hi}" step="{step}" value="{v}" aria-label="{label}"></label>'
                f'<span class="widget-value">{v}</span></div>')
    if name == "OutputModel":
        return '<div class="widget-output">' + "".join(_static_output(o) for o in s.get("outputs", [])) + "</div>"
    desc = html.escape(str(s.get("description", "") or s.get("value", "")))
    return f'<div class="widget-other">{desc}</div>'


def _static_output(output: dict) -> str:
    data = output.get("data", {})
    if output.get("output_type") == "stream":
        return f'<pre class="widget-stream">{html.escape(output.get("text", ""))}</pre>'
    if "image/png" in data:
        return f'<img alt="plot (stored state)" src="data:image/png;base64,{data["image/png"].strip()}">'
    if "text/html" in data:
        return data["text/html"]
    return f'<pre>{html.escape(data.get("text/plain", ""))}</pre>'


def _join(value) -> str:
    return "".join(value) if isinstance(value, list) else value


def _prepare(nb, lecturer: bool):
    """The notebook as the site shows it: solutions out (public build), outputs made static."""
    from .student import student_notebook

    if not lecturer:
        nb = student_notebook(nb)
    widgets = nb.metadata.get("widgets", {}).get("application/vnd.jupyter.widget-state+json", {})
    state = widgets.get("state", {})
    for cell in nb.cells:
        for output in cell.get("outputs", []):
            data = output.get("data")
            if not data:
                continue
            view = data.get("application/vnd.jupyter.widget-view+json")
            if view is not None:
                output["data"] = {"text/html": '<div class="widget-static" title="stored state: launch in '
                                  'Binder to move the sliders">' + _static_widget(view["model_id"], state) + "</div>"}
                continue
            if "text/html" in data:
                text = _FA_LINK.sub("", _join(data["text/html"]))
                data["text/html"] = _FA_ICON.sub(lambda m: _FA_ICONS.get(m.group(1), "&#9679;"), text)
            if "text/markdown" in data and "text/html" not in data:
                data["text/markdown"] = _PRODUCT_STAR.sub(r"\\*", _join(data["text/markdown"]))
    nb.metadata.pop("widgets", None)
    return nb


# -- links ---------------------------------------------------------------------------------------

def _rewrite_links(body: str, page: Page, by_source: dict, repository: str) -> str:
    """Links to notebooks become links to their pages; links to other files of the repository
    point at the repository; links inside the page and to other hosts stay."""
    here = PurePosixPath(page.href).parent

    def fix(match):
        href = html.unescape(match.group(2))
        parts = urlsplit(href)
        if parts.scheme or parts.netloc or href.startswith("#") or not parts.path:
            return match.group(0)
        target = os.path.normpath(str(PurePosixPath(page.source).parent / parts.path)).replace(os.sep, "/")
        frag = f"#{parts.fragment}" if parts.fragment else ""
        if target in by_source:
            new = os.path.relpath(by_source[target].href, str(here) or ".").replace(os.sep, "/") + frag
        else:
            new = f"https://github.com/{repository}/blob/HEAD/" + quote(
                os.path.normpath(f"notebooks/{target}").replace(os.sep, "/")) + frag
        return match.group(1) + html.escape(new) + match.group(3)

    return _HREF.sub(fix, body)


# -- the page ------------------------------------------------------------------------------------

_MATHJAX_CONFIG = """<script type="text/x-mathjax-config">
MathJax.Hub.Config({
  tex2jax: {inlineMath: [['$', '$'], ['\\\\(', '\\\\)']], displayMath: [['$$', '$$'], ['\\\\[', '\\\\]']],
            processEscapes: true, processEnvironments: true},
  displayAlign: 'center', messageStyle: 'none', showMathMenu: false,
  menuSettings: {zoom: 'None'},
  'HTML-CSS': {availableFonts: [], preferredFont: null, webFont: 'STIX-Web', imageFont: null,
               linebreaks: {automatic: true}}
});
MathJax.Hub.Queue(function () { document.documentElement.setAttribute('data-math-typeset', 'yes'); });
</script>"""

_CSS = """
body { margin: 0; font: 16px/1.5 system-ui, -apple-system, "Segoe UI", sans-serif; color: #1b1b1b; }
.layout { display: flex; min-height: 100vh; }
nav.course { width: 17rem; flex: none; background: #f4f5f7; border-right: 1px solid #ddd;
  padding: 1rem; font-size: 14px; position: sticky; top: 0; align-self: flex-start; max-height: 100vh;
  overflow-y: auto; box-sizing: border-box; }
nav.course h2 { font-size: 13px; text-transform: uppercase; color: #555; margin: 1rem 0 .3rem; }
nav.course ol { margin: 0; padding-left: 0; list-style: none; }
nav.course li { margin: .2rem 0; }
nav.course a { color: #1a4f8a; text-decoration: none; }
nav.course li.current > a { font-weight: 700; color: #000; }
main { flex: 1; min-width: 0; max-width: 60rem; padding: 1rem 2rem 4rem; }
.topbar { display: flex; gap: 1rem; align-items: center; justify-content: space-between;
  border-bottom: 1px solid #ddd; padding-bottom: .5rem; margin-bottom: 1rem; font-size: 14px; }
a.binder { background: #e66581; color: #fff; padding: .25rem .7rem; border-radius: 4px; text-decoration: none; }
.build-kind { color: #666; }
.pager { display: flex; justify-content: space-between; border-top: 1px solid #ddd; margin-top: 2rem;
  padding-top: .7rem; }
table { border-collapse: collapse; margin: .7rem 0; font-size: 14px; display: block; overflow-x: auto; }
th, td { border: 1px solid #ccc; padding: .25rem .5rem; vertical-align: top; text-align: left; }
th { background: #f0f0f0; }
pre, code { font-family: ui-monospace, "DejaVu Sans Mono", monospace; font-size: 13.5px; }
pre { margin: 0; white-space: pre-wrap; word-break: break-word; }
.cell { margin: .8rem 0; }
.input_area, .jp-InputArea { background: #f7f7f9; border: 1px solid #e3e3e8; border-radius: 3px; padding: .4rem .6rem;
  overflow-x: auto; }
.prompt, .input_prompt, .output_prompt { display: none; }
.output_area, .output_subarea { overflow-x: auto; }
.output_subarea { padding: .3rem 0; }
.output_stderr { background: #fff3f3; }
.output_png img, .output_subarea img, .widget-output img { max-width: 100%; height: auto; }
.widget-static { border: 1px dashed #aaa; padding: .5rem; }
.widget-slider { display: flex; gap: .5rem; align-items: center; font-size: 14px; }
.widget-slider input { width: 14rem; margin-left: .5rem; }
.text_cell_render { padding: .2rem 0; }
.anchor-link { display: none; }
"""


def _nav(pages: list[Page], current: Page, lecturer: bool) -> str:
    here = PurePosixPath(current.href).parent
    rel = lambda p: os.path.relpath(p.href, str(here) or ".").replace(os.sep, "/")  # noqa: E731
    out, section = ['<nav class="course" aria-label="course">',
                    f'<a href="{rel(Page("index", "", ""))}"><strong>invpend course</strong></a>'], None
    for p in pages:
        if p.section != section:
            if section is not None:
                out.append("</ol>")
            section = p.section
            out.append(f"<h2>{html.escape(section)}</h2><ol>")
        cls = ' class="current"' if p == current else ""
        out.append(f'<li{cls}><a href="{rel(p)}">{html.escape(p.title)}</a></li>')
    out.append("</ol></nav>")
    return "".join(out)


def _page_html(title, body, nav, pager, static, binder, lecturer, pygments_css) -> str:
    kind = "lecturer build: solutions included" if lecturer else "solutions are left out of this site"
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(title)} — invpend</title>
<link rel="icon" href="data:,">
<link rel="stylesheet" href="{static}/site.css">
<style>{pygments_css}</style>
{_MATHJAX_CONFIG}
<script src="{static}/mathjax/MathJax.js?config=TeX-AMS-MML_HTMLorMML-full"></script>
</head><body><div class="layout">{nav}<main>
<div class="topbar"><span class="build-kind">{kind}</span>
<a class="binder" href="{html.escape(binder)}">launch in Binder</a></div>
{body}
{pager}
</main></div></body></html>
"""


def _pager(pages, i, here) -> str:
    rel = lambda p: os.path.relpath(p.href, str(here) or ".").replace(os.sep, "/")  # noqa: E731
    prev = f'<a rel="prev" href="{rel(pages[i - 1])}">&larr; {html.escape(pages[i - 1].title)}</a>' if i > 0 else "<span></span>"
    nxt = (f'<a rel="next" href="{rel(pages[i + 1])}">{html.escape(pages[i + 1].title)} &rarr;</a>'
           if i + 1 < len(pages) else "<span></span>")
    return f'<div class="pager">{prev}{nxt}</div>'


def _patch_mathjax(root: Path) -> None:
    """MathJax 2's HTML-CSS output measures text against a font loaded from ``about:blank``, which
    Chromium refuses with a console error; a ``local()`` font that does not exist does the same
    job without a request."""
    config = root / "config" / "TeX-AMS-MML_HTMLorMML-full.js"
    text = config.read_text(encoding="utf-8")
    blank = "\"font-family\":\"MathJax_Blank\",src:\"url('about:blank')\""
    if blank not in text:
        raise FileNotFoundError(f"unexpected MathJax copy: {config} has no MathJax_Blank font to patch")
    config.write_text(text.replace(blank, blank.replace("url('about:blank')", "local('MathJax_Blank')")),
                      encoding="utf-8")


def _prepare_out(out: Path) -> None:
    if out.exists():
        if not out.is_dir():
            raise FileExistsError(f"{out} exists and is not a folder")
        if any(out.iterdir()) and not (out / MARKER).is_file():
            raise FileExistsError(f"{out} is not empty and holds no site built by invpend: choose another folder")
        shutil.rmtree(out)
    out.mkdir(parents=True)


def build_site(out_dir, notebooks_dir, *, lecturer: bool = False, repository: str = BINDER_REPOSITORY) -> list[Path]:
    """Build the course website into ``out_dir`` from the stored notebooks; nothing is executed.

    Parameters
    ----------
    out_dir : str or Path
        Where the site goes. Created if missing; a folder that holds a site built here before is
        replaced; any other non-empty folder is refused.
    notebooks_dir : str or Path
        The course's ``notebooks/`` folder.
    lecturer : bool
        Keep the solutions (a lecturer build); default: leave them out.
    repository : str
        GitHub ``owner/name`` for the Binder and source links.

    Returns
    -------
    list of Path
        The HTML pages written, index first.

    Raises
    ------
    FileNotFoundError
        If ``notebooks_dir`` has no notebooks, or the MathJax copy (``pip install invpend[site]``)
        is not installed.
    FileExistsError
        If ``out_dir`` is not empty and not a site built by this function.
    """
    from pygments.formatters import HtmlFormatter

    t0 = time.perf_counter()
    notebooks_dir = Path(notebooks_dir)
    pages = course_pages(notebooks_dir)
    try:
        import jupyter_server_mathjax
    except ModuleNotFoundError:
        raise FileNotFoundError("the site needs a local MathJax: pip install 'invpend[site]' "
                                "(jupyter-server-mathjax)") from None
    mathjax = Path(jupyter_server_mathjax.__file__).parent / "static"
    out = Path(out_dir)
    _prepare_out(out)
    (out / MARKER).write_text("built by python -m invpend site; the command replaces this folder\n", encoding="utf-8")
    shutil.copytree(mathjax, out / "_static" / "mathjax")
    _patch_mathjax(out / "_static" / "mathjax")
    (out / "_static" / "site.css").write_text(_CSS, encoding="utf-8")
    pygments_css = HtmlFormatter().get_style_defs(".highlight")
    bodies = _page_bodies(pages, notebooks_dir, lecturer, repository)
    written = []
    for i, page in enumerate(pages):
        body, binder = bodies[page]
        here = PurePosixPath(page.href).parent
        static = os.path.relpath("_static", str(here) or ".").replace(os.sep, "/")
        target = out / page.href
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(_page_html(page.title, body, _nav(pages, page, lecturer), _pager(pages, i, here),
                                     static, binder, lecturer, pygments_css), encoding="utf-8")
        written.append(target)
    written.insert(0, _write_index(out, pages, lecturer, repository, pygments_css))
    (out / "build.json").write_text(json.dumps({"pages": [str(p.relative_to(out)) for p in written],
                                                "lecturer": lecturer,
                                                "seconds": round(time.perf_counter() - t0, 2)}, indent=1),
                                    encoding="utf-8")
    return written


def _page_bodies(pages, notebooks_dir: Path, lecturer: bool, repository: str) -> dict:
    """Page -> (its HTML body with the links rewritten, its Binder address), from the stored notebooks."""
    import nbformat
    from nbconvert import HTMLExporter
    from nbconvert.filters.markdown_mistune import markdown2html_mistune

    # The classic template passes every highlighted code cell through bleach (clean_html): half of
    # the build time, for HTML that Pygments has already escaped. The course's own code is not
    # untrusted input, so that pass is skipped.
    exporter = HTMLExporter(template_name="basic", exclude_input_prompt=True, exclude_output_prompt=True,
                            filters={"clean_html": lambda text: text})
    by_source = {p.source: p for p in pages}
    bodies = {}
    for page in pages:
        path = notebooks_dir / page.source
        if page.source == GUIDE:
            body = markdown2html_mistune(path.read_text(encoding="utf-8"))
            binder = binder_url("00_course_map.ipynb", repository)
        else:
            nb = _prepare(nbformat.read(path, as_version=4), lecturer)
            body, _ = exporter.from_notebook_node(nb)
            binder = binder_url(page.source, repository)
        bodies[page] = (_rewrite_links(body, page, by_source, repository), binder)
    return bodies


def _write_index(out: Path, pages, lecturer: bool, repository: str, pygments_css: str) -> Path:
    """The site's front page: the pages by section."""
    index = Page("index", "invpend: the inverted pendulum of Matsuzaka (1990)", "")
    items, section = [], None
    for p in pages:
        if p.section != section:
            items.append(("</ol>" if section else "") + f"<h2>{html.escape(p.section)}</h2><ol>")
            section = p.section
        items.append(f'<li><a href="{p.href}">{html.escape(p.title)}</a></li>')
    body = ("<h1>invpend: a course on, and a replication of, Matsuzaka (1990)</h1>"
            "<p>Modelling and control of an inverted pendulum, rebuilt, checked and taught. Every page "
            "shows the outputs stored with its notebook; launch it in Binder to run it.</p>"
            + "".join(items) + "</ol>")
    path = out / "index.html"
    path.write_text(_page_html(index.title, body, _nav(pages, index, lecturer), "", "_static",
                               binder_url("00_course_map.ipynb", repository), lecturer, pygments_css),
                    encoding="utf-8")
    return path
