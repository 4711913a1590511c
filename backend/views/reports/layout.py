"""The reports' page: A4, a header naming clinic and report, a numbered footer, real text.

Text is set in DejaVu Sans (shipped with matplotlib, so the plots and the text match and θ,
λ, σ, ± are real searchable characters, which reportlab's built-in fonts cannot encode),
shaped by HarfBuzz (uharfbuzz) so that combining marks sit where they belong: θ̂ is θ and a
combining circumflex, which unshaped text does not place over the θ.
"""

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

import matplotlib
from matplotlib.figure import Figure
from pypdf import PdfReader, PdfWriter, Transformation
from reportlab.lib import colors
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import ParagraphStyle
from reportlab.lib.units import mm
from reportlab.pdfbase import pdfmetrics
from reportlab.pdfbase.ttfonts import TTFont
from reportlab.pdfgen.canvas import Canvas
from reportlab.platypus import Flowable, Paragraph, SimpleDocTemplate, Table, TableStyle

from backend.views.reports import figures
from backend.views.reports.data import Provenance

MARGIN = 18 * mm
TEXT_WIDTH = A4[0] - 2 * MARGIN
FONT, BOLD = "DejaVuSans", "DejaVuSans-Bold"
GRID = colors.HexColor("#cccccc")
SHADE = colors.HexColor("#f2f2f2")


def _register_fonts() -> None:
    """Before any paragraph is made: reportlab resolves a style's font when it parses text."""
    folder = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
    for name in (FONT, BOLD):
        pdfmetrics.registerFont(TTFont(name, str(folder / f"{name}.ttf"), shapable=True))
    pdfmetrics.registerFontFamily(FONT, normal=FONT, bold=BOLD, italic=FONT, boldItalic=BOLD)


_register_fonts()


def _style(name: str, size: float, **kwargs: Any) -> ParagraphStyle:
    return ParagraphStyle(
        name, **{"fontName": FONT, "fontSize": size, "leading": size * 1.3, **kwargs}
    )


STYLES = {
    "title": _style("title", 16, fontName=BOLD, spaceAfter=2 * mm),
    "h2": _style("h2", 11.5, fontName=BOLD, spaceBefore=4 * mm, spaceAfter=2 * mm),
    "body": _style("body", 9, spaceAfter=1.5 * mm),
    "small": _style("small", 7.5, textColor=colors.HexColor("#444444"), spaceAfter=1.5 * mm),
    "cell": _style("cell", 8.5),
    "result": _style("result", 13, fontName=BOLD, spaceBefore=3 * mm, spaceAfter=1 * mm),
}


def text(value: str, style: str = "body") -> Paragraph:
    """A paragraph of plain text (escaped: patient data never becomes markup)."""
    return Paragraph(escape(value), STYLES[style])


def lines(value: str, style: str = "body") -> Paragraph:
    """Free text with its line breaks kept (escaped); a long one flows on over pages."""
    return Paragraph("<br/>".join(escape(line) for line in value.splitlines()), STYLES[style])


def markup(value: str, style: str = "body") -> Paragraph:
    """A paragraph with reportlab's inline markup (<b>…</b>); only for the report's own words."""
    return Paragraph(value, STYLES[style])


def table(
    rows: Sequence[Sequence[str]],
    widths: Sequence[float],
    header: bool = False,
    label_columns: Sequence[int] = (0,),
) -> Table:
    """A grid of plain-text cells, shaded: the header row, or else the label columns."""
    cells = [[text(str(c), "cell") for c in row] for row in rows]
    shade = [((0, 0), (-1, 0))] if header else [((c, 0), (c, -1)) for c in label_columns]
    commands = [
        ("GRID", (0, 0), (-1, -1), 0.4, GRID),
        ("VALIGN", (0, 0), (-1, -1), "TOP"),
        ("TOPPADDING", (0, 0), (-1, -1), 2),
        ("BOTTOMPADDING", (0, 0), (-1, -1), 2),
        ("LEFTPADDING", (0, 0), (-1, -1), 4),
        ("RIGHTPADDING", (0, 0), (-1, -1), 4),
        *(("BACKGROUND", start, end, SHADE) for start, end in shade),
    ]
    result = Table(cells, colWidths=list(widths), repeatRows=1 if header else 0, hAlign="LEFT")
    result.setStyle(TableStyle(commands))
    return result


def key_values(rows: Sequence[tuple[str, str]], label_width: float = 45 * mm) -> Table:
    return table(rows, (label_width, TEXT_WIDTH - label_width))


class FigureSlot(Flowable):
    """Room for a figure, the text width wide; `build` stamps the figure's own PDF page into
    it (reportlab cannot draw a PDF page itself), so the plot stays vector, text included."""

    def __init__(self, fig: Figure) -> None:
        super().__init__()
        self.page = PdfReader(io.BytesIO(figures.to_pdf(fig))).pages[0]
        self.scale = TEXT_WIDTH / float(self.page.mediabox.width)
        self.width, self.height = TEXT_WIDTH, float(self.page.mediabox.height) * self.scale
        self.placed: tuple[int, float, float] | None = None
        """(page number, x, y) of the lower left corner, once drawn."""

    def wrap(self, available_width: float, available_height: float) -> tuple[float, float]:
        return self.width, self.height

    def draw(self) -> None:
        self.placed = (self.canv.getPageNumber(), *self.canv.absolutePosition(0, 0))


def _stamp(pdf: bytes, slots: Sequence[FigureSlot]) -> bytes:
    writer = PdfWriter(clone_from=PdfReader(io.BytesIO(pdf)))
    for slot in slots:
        number, x, y = slot.placed
        place = Transformation().scale(slot.scale).translate(x, y)
        writer.pages[number - 1].merge_transformed_page(slot.page, place)
    out = io.BytesIO()
    writer.write(out)
    return out.getvalue()


class _NumberedCanvas(Canvas):
    """Holds every page until the end, so each footer can say 'page i of n'."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._pages: list[dict[str, Any]] = []

    def showPage(self) -> None:  # reportlab's name
        self._pages.append(dict(self.__dict__))
        self._startPage()

    def save(self) -> None:
        for page in self._pages:
            self.__dict__.update(page)
            self.setFont(FONT, 7.5)
            self.setFillColor(colors.HexColor("#444444"))
            self.drawRightString(
                A4[0] - MARGIN, MARGIN / 2, f"page {self._pageNumber} of {len(self._pages)}"
            )
            super().showPage()
        super().save()


def build(story: list[Flowable], title: str, subject: str, provenance: Provenance) -> bytes:
    """The PDF of `story`: A4, a header with clinic and `title`, footer with who made it."""
    out = io.BytesIO()

    def decorate(canvas: Canvas, doc: SimpleDocTemplate) -> None:
        canvas.saveState()
        canvas.setFont(FONT, 7.5)
        canvas.setFillColor(colors.HexColor("#444444"))
        top = A4[1] - MARGIN / 2
        canvas.drawString(MARGIN, top, provenance.clinic)
        canvas.drawRightString(A4[0] - MARGIN, top, f"{title} · {subject}")
        canvas.line(MARGIN, top - 2 * mm, A4[0] - MARGIN, top - 2 * mm)
        made = (
            f"{provenance.at(provenance.generated_at, seconds=False)} by {provenance.generated_by}"
        )
        canvas.drawString(MARGIN, MARGIN / 2, f"SynergyFit {title.lower()} · generated {made}")
        canvas.restoreState()

    doc = SimpleDocTemplate(
        out,
        pagesize=A4,
        leftMargin=MARGIN,
        rightMargin=MARGIN,
        topMargin=MARGIN,
        bottomMargin=MARGIN,
        title=f"{title}: {subject}",
        author=provenance.clinic,
        creator="SynergyFit",
    )
    slots = [f for f in story if isinstance(f, FigureSlot)]  # build consumes the story
    doc.build(story, onFirstPage=decorate, onLaterPages=decorate, canvasmaker=_NumberedCanvas)
    return _stamp(out.getvalue(), slots)
