"""report.html and report.pdf from a results folder, through jinja2 templates.

Both formats render the same context (report.content), so they hold the same numbers. The
HTML is one self-contained file (inline CSS and SVG, no network); the PDF is typst's, from a
typst source the second template writes, with the same figures as SVG files. Templates come
from `templates` when given, else from those shipped with oscbudget (reports/templates in
the source tree, oscbudget/templates in the wheel).
"""

from __future__ import annotations

import tempfile
from functools import lru_cache
from importlib import resources
from pathlib import Path

import jinja2
import matplotlib
from jinja2.exceptions import SecurityError
from jinja2.sandbox import SandboxedEnvironment
from markupsafe import Markup, escape

from oscbudget.errors import ResultsError
from oscbudget.results.files import write_atomic
from oscbudget.results.folder import ResultsFolder

HTML = "report.html"
PDF = "report.pdf"
_NAMES = ("report.html.j2", "report.typ.j2", "paper.html.j2", "paper.typ.j2")


def template_dir(templates: str | Path | None = None) -> Path:
    """Where the templates are: the given folder, the wheel's copy, or the source tree's.

    Parameters
    ----------
    templates : str or Path, optional
        A folder given by the user.

    Returns
    -------
    Path
    """
    if templates is not None:
        path = Path(templates)
        if not path.is_dir():
            raise ResultsError(f"--templates {path}: not a folder")
        return path
    try:
        shipped = Path(str(resources.files("oscbudget") / "templates"))
    except (ModuleNotFoundError, TypeError):  # pragma: no cover
        shipped = None
    if shipped is not None and (shipped / _NAMES[0]).is_file():
        return shipped
    return Path(__file__).resolve().parents[2] / "reports" / "templates"


#: the fonts the PDF falls back to beside typst's own (it reads no system font): matplotlib's
#: DejaVu, the same files on every install
PDF_FONTS = Path(matplotlib.get_data_path()) / "fonts" / "ttf"


@lru_cache(maxsize=1)
def _pdf_glyphs() -> frozenset[int]:
    """The characters the PDF's fallback font has a glyph for (DejaVu Sans's character map;
    typst's own Libertinus covers no more of a name than it)."""
    from matplotlib.ft2font import FT2Font

    return frozenset(FT2Font(str(PDF_FONTS / "DejaVuSans.ttf")).get_charmap())


def pdf_missing(text: str) -> list[str]:
    """The characters of text the PDF has no glyph for (CJK, among others), in order.

    Parameters
    ----------
    text : str
        User text (a name, the profile).

    Returns
    -------
    list of str
    """
    glyphs = _pdf_glyphs()
    return sorted({c for c in text if not c.isspace() and ord(c) not in glyphs})


def typst_string(value: object) -> str:
    """A typst string literal: user text is shown as text, never read as markup or code;
    a character the PDF has no glyph for is written as its code point (U+4E2D), where it
    would print as an empty box (report.html shows it as written).

    Parameters
    ----------
    value : object
        The text.

    Returns
    -------
    str
    """
    text = str(value)
    for c in pdf_missing(text):
        text = text.replace(c, f"U+{ord(c):04X}")
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\r", "") + '"'


def _breakable(name: str) -> Markup:
    """A metric name that may wrap after its dots and underscores (escaped, then <wbr>)."""
    text = str(escape(name))
    return Markup(text.replace(".", ".<wbr>").replace("_", "_<wbr>"))


def _environments(folder: Path) -> tuple[jinja2.Environment, jinja2.Environment]:
    """jinja2's sandbox for every template, the shipped ones and a user's (--templates): a
    template reaches the context it is given, not Python (no attribute of a function's
    globals, no os.popen)."""
    loader = jinja2.FileSystemLoader(str(folder))
    html_env = SandboxedEnvironment(loader=loader, autoescape=True, undefined=jinja2.StrictUndefined)
    html_env.filters["brk"] = _breakable
    typ_env = SandboxedEnvironment(loader=loader, autoescape=False, undefined=jinja2.StrictUndefined)
    typ_env.filters["t"] = typst_string
    return html_env, typ_env


def render_pair(stem: str, ctx: dict, templates: str | Path | None) -> tuple[str, str]:
    folder = template_dir(templates)
    html_env, typ_env = _environments(folder)
    try:
        return (html_env.get_template(f"{stem}.html.j2").render(**ctx),
                typ_env.get_template(f"{stem}.typ.j2").render(**ctx))
    except jinja2.TemplateNotFound as exc:
        raise ResultsError(f"no template {exc.name} in {folder}") from None
    except SecurityError as exc:
        raise ResultsError(f"the report template {_failing_line(exc, folder)} reaches outside its context, which "
                           f"the sandbox refuses: {exc}") from None
    except jinja2.TemplateSyntaxError as exc:
        raise ResultsError(f"the report template {exc.filename or folder} line {exc.lineno} is not a template: "
                           f"{exc.message}") from None
    except jinja2.TemplateError as exc:
        raise ResultsError(f"the report template {_failing_line(exc, folder)} failed: {exc}") from None
    except Exception as exc:  # a user's template may divide by zero or call what fails; the shipped ones are ours
        if templates is None:
            raise
        raise ResultsError(f"the report template {_failing_line(exc, folder)} failed: {type(exc).__name__}: "
                           f"{exc}") from None


def _failing_line(exc: BaseException, folder: Path) -> str:
    """Where in a template an error was raised: 'NAME line N' (jinja2 puts the template's
    own lines into the traceback), or the folder."""
    tb, where = exc.__traceback__, str(folder)
    while tb is not None:
        name = tb.tb_frame.f_code.co_filename
        if name.endswith(".j2"):
            where = f"{name} line {tb.tb_lineno}"
        tb = tb.tb_next
    return where


def render(outdir: str | Path, templates: str | Path | None = None) -> tuple[str, str, dict[str, str]]:
    """A run's report as text: the HTML, the typst source and its figure files.

    Parameters
    ----------
    outdir : str or Path
        The results folder.
    templates : str or Path, optional
        Templates to use instead of the shipped ones.

    Returns
    -------
    html, typ : str
    files : dict
        name -> SVG.
    """
    from oscbudget.report.content import context

    ctx = context(outdir)
    ctx["libraries"] = ", ".join(f"{k} {v}" for k, v in (ctx["provenance"].get("libraries") or {}).items())
    missing = pdf_missing(ctx["name"] + ctx["profile_text"])
    ctx["pdf_note"] = (f"The PDF's fonts have no glyph for {len(missing)} character(s) of the name or the profile "
                       f"({', '.join(f'U+{ord(c):04X}' for c in missing[:8])}{' ...' if len(missing) > 8 else ''}): "
                       "each is written as its code point; report.html shows them as written.") if missing else ""
    html, typ = render_pair("report", ctx, templates)
    return html, typ, {f"{k}.svg": v for k, v in ctx["figures"].items() if v}


def write_pair(out: Path, stem: str, html: str, typ: str, files: dict[str, str]) -> tuple[Path, Path]:
    """Write OUT/stem.html and OUT/stem.pdf (typst from the source and its SVG files),
    each by temp file and rename.

    Parameters
    ----------
    out : Path
        The folder.
    stem : str
        report or paper.
    html, typ : str
        The HTML and the typst source.
    files : dict
        name -> SVG, beside the typst source.

    Returns
    -------
    html, pdf : Path
    """
    import typst

    with tempfile.TemporaryDirectory(prefix=".report-", dir=out) as tmp:
        src = Path(tmp)
        for name, svg in files.items():
            (src / name).write_text(svg)
        (src / f"{stem}.typ").write_text(typ)
        try:
            pdf = typst.compile(str(src / f"{stem}.typ"), root=str(src), ignore_system_fonts=True,
                                font_paths=[str(PDF_FONTS)])
        except Exception as exc:  # typst reports template errors as one exception type per release
            raise ResultsError(f"typst could not make the PDF: {exc}") from None
        for name, data in ((f"{stem}.html", html), (f"{stem}.pdf", pdf)):
            write_atomic(out / name, data)
    return out / f"{stem}.html", out / f"{stem}.pdf"


def write_report(outdir: str | Path, templates: str | Path | None = None) -> tuple[Path, Path]:
    """Write report.html and report.pdf into outdir (each by temp file and rename).

    Parameters
    ----------
    outdir : str or Path
        The results folder.
    templates : str or Path, optional
        Templates to use instead of the shipped ones.

    Returns
    -------
    html, pdf : Path
    """
    out = Path(outdir)
    import pyarrow as pa

    try:
        html, typ, files = render(out, templates)
    except ResultsError:
        raise
    except (OSError, KeyError, ValueError, pa.ArrowException) as exc:
        raise ResultsError(f"{out}: the saved results cannot be read ({type(exc).__name__}: {exc}); run again to "
                           "rebuild them") from None
    try:
        pair = write_pair(out, "report", html, typ, files)
        ResultsFolder(out).claim([p.name for p in pair])
    except ResultsError:
        raise
    except OSError as exc:
        raise ResultsError(f"{out}: cannot write the report there ({exc.strerror or exc})") from None
    return pair
