"""One picture per split for the board page: FVD against the table's ranking score, one point per entry (inline SVG).

The y axis is the table's first ranking key that is not FVD and tells the entries apart (expert SR, exec SR,
trajectory error), else motion similarity; the x axis is FVD. Filled circles are ``h2r`` entries, squares
``hi2r``; an oracle is hollow. Entries without one of the two numbers are named under the picture. No
script, no network: the page's Content-Security-Policy allows inline SVG as it is.
"""

from __future__ import annotations

from html import escape

from h2r_bench.leaderboard.table import Entry, SplitBoard
from h2r_bench.metrics.registry import METRICS

X_KEY = "fvd"
FALLBACK_Y = "motion_similarity"
WIDTH, HEIGHT = 720, 300  # the height grows with the entries, so that every label has its line
LEFT, RIGHT, TOP, BOTTOM = 56, 230, 16, 40  # margins: the right one holds the point labels
COLORS = {"h2r": "#1f6feb", "hi2r": "#d2691e"}


def y_key(board: SplitBoard) -> str:
    """The ranking key the picture shows against FVD (see the module docstring)."""
    for key in board.rank_by:
        if key in (X_KEY, "psnr"):
            continue
        values = {e.cells[key].value for e in board.entries if not e.oracle and e.cells[key].value is not None}
        if len(values) > 1:
            return key
    return FALLBACK_Y


def _scale(values: list[float], lo_px: float, hi_px: float, lower: float, upper: float):
    lo, hi = min(values), max(values)
    if hi == lo:
        lo, hi = lo - (abs(lo) * 0.1 or 1.0), hi + (abs(hi) * 0.1 or 1.0)
    pad = (hi - lo) * 0.08
    lo, hi = max(lo - pad, lower), min(hi + pad, upper)
    return lo, hi, (lambda v: lo_px + (v - lo) / (hi - lo) * (hi_px - lo_px))


def _ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    import math

    step = 10 ** math.floor(math.log10((hi - lo) / n))
    step *= next(m for m in (1, 2, 2.5, 5, 10) if (hi - lo) / (step * m) <= n)
    first = math.ceil(lo / step) * step
    return [first + i * step for i in range(int((hi - first) / step) + 1)]


def _label_rows(ys: list[float], top: float, bottom: float, gap: float = 13.0) -> list[float]:
    """Label heights (px), each near its point's ``y``, at least ``gap`` apart and inside [top, bottom]."""
    order = sorted(range(len(ys)), key=lambda i: ys[i])
    placed = [0.0] * len(ys)
    last = top - gap
    for i in order:  # downwards: no two closer than gap
        placed[i] = last = max(ys[i], last + gap)
    limit = bottom
    for i in reversed(order):  # then upwards from the bottom edge, where the first pass ran past it
        placed[i] = limit = min(placed[i], limit)
        limit -= gap
    return placed


def split_plot(board: SplitBoard) -> str:
    """``<figure>`` with the split's SVG picture and its caption (HTML)."""
    yk = y_key(board)
    xm, ym = METRICS[X_KEY], METRICS[yk]
    shown: list[Entry] = [e for e in board.entries if e.cells[X_KEY].value is not None and e.cells[yk].value is not None]
    missing = [e for e in board.entries if e not in shown]
    caption = (f"{escape(xm.label)} ({'higher' if xm.higher_is_better else 'lower'} is better) against "
               f"{escape(ym.label)} ({'higher' if ym.higher_is_better else 'lower'} is better), one point per entry: "
               "● h2r, ■ hi2r, hollow = oracle.")
    if missing:
        caption += " Not plotted (a value is n/a): " + ", ".join(f"{escape(e.method)} ({e.mode})" for e in missing) + "."
    if not shown:
        return f'<figure class="plot"><figcaption>{caption}</figcaption></figure>'
    height = max(HEIGHT, TOP + BOTTOM + 13 * len(shown))
    x_lo, x_hi, sx = _scale([e.cells[X_KEY].value for e in shown], LEFT, WIDTH - RIGHT, xm.lower, xm.upper)
    y_lo, y_hi, sy = _scale([e.cells[yk].value for e in shown], height - BOTTOM, TOP, ym.lower, ym.upper)
    parts = [f'<line x1="{LEFT}" y1="{height - BOTTOM}" x2="{WIDTH - RIGHT}" y2="{height - BOTTOM}" class="axis"/>',
             f'<line x1="{LEFT}" y1="{TOP}" x2="{LEFT}" y2="{height - BOTTOM}" class="axis"/>']
    for t in _ticks(x_lo, x_hi):
        x = sx(t)
        parts.append(f'<line x1="{x:.1f}" y1="{height - BOTTOM}" x2="{x:.1f}" y2="{height - BOTTOM + 4}" class="axis"/>'
                     f'<text x="{x:.1f}" y="{height - BOTTOM + 16}" text-anchor="middle">{t:g}</text>')
    for t in _ticks(y_lo, y_hi):
        y = sy(t)
        parts.append(f'<line x1="{LEFT - 4}" y1="{y:.1f}" x2="{WIDTH - RIGHT}" y2="{y:.1f}" class="grid"/>'
                     f'<text x="{LEFT - 7}" y="{y + 4:.1f}" text-anchor="end">{t:g}</text>')
    parts.append(f'<text x="{(LEFT + WIDTH - RIGHT) / 2:.0f}" y="{height - 6}" text-anchor="middle" class="title">'
                 f'{escape(xm.header)}</text>')
    parts.append(f'<text x="14" y="{(TOP + height - BOTTOM) / 2:.0f}" text-anchor="middle" class="title" '
                 f'transform="rotate(-90 14 {(TOP + height - BOTTOM) / 2:.0f})">{escape(ym.header)}</text>')
    points = [(sx(e.cells[X_KEY].value), sy(e.cells[yk].value), e.method) for e in shown]
    rows = _label_rows([y for _, y, _ in points], TOP, height - BOTTOM)
    for e, (x, y, _), label_y in zip(shown, points, rows):
        color = COLORS.get(e.mode, "#555")
        fill = "none" if e.oracle else color
        tip = escape(f"{e.method} ({e.mode}): {xm.label} {xm.format(e.cells[X_KEY].value)}, "
                     f"{ym.label} {ym.format(e.cells[yk].value)}", quote=True)
        mark = (f'<circle cx="{x:.1f}" cy="{y:.1f}" r="5"' if e.mode != "hi2r" else
                f'<rect x="{x - 4.5:.1f}" y="{y - 4.5:.1f}" width="9" height="9"')
        parts.append(f'<g data-point="{escape(e.method, quote=True)}" data-mode="{escape(e.mode)}"><title>{tip}</title>'
                     f'{mark} fill="{fill}" stroke="{color}" stroke-width="1.5"/>'
                     f'<line x1="{x + 6:.1f}" y1="{y:.1f}" x2="{WIDTH - RIGHT + 4}" y2="{label_y:.1f}" class="lead"/>'
                     f'<text x="{WIDTH - RIGHT + 8}" y="{label_y + 4:.1f}">{escape(e.method)} ({escape(e.mode)})</text></g>')
    svg = (f'<svg viewBox="0 0 {WIDTH} {height}" width="{WIDTH}" height="{height}" role="img" '
           f'aria-label="{escape(xm.label)} against {escape(ym.label)}">' + "".join(parts) + "</svg>")
    return f'<figure class="plot">{svg}<figcaption>{caption}</figcaption></figure>'
