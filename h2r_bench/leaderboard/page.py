"""``leaderboard/index.html``: one self-contained page, a tab per split, columns sortable by click.

No network: CSS and JS are inline and a Content-Security-Policy forbids every other source. The first screen
(1280 x 800) is the main split's tables (``present.board_order``: ``sim-h2r/test`` is the first and default tab):
a one-line header, the tabs, then per split one table per mode, so that the rank column (the board's rank within
the mode) stays a rank whatever the sort; below them the split's notes and its picture (``plot.split_plot``: FVD
against the ranking score, inline SVG), and the long legend folded in a ``<details>`` under all tables. Columns
that are n/a on every row of a table (SR and preference until a study exists) are folded behind a toggle button
(``aria-expanded``, ``aria-controls``): their cells stay in the DOM and sort as any other, and without JS they are
shown. The tables are rendered here (readable without JS); the script only reorders rows and folds columns. A URL
hash selects the tab and sort on load through the same ``sortTables`` the header buttons call:

    index.html#tab=sim-h2r/tiny&sort=psnr&dir=desc

Numbers sort numerically, text by locale; n/a (an empty ``data-value``) sorts last in both directions.
The page fits a 1280 px window: intervals wrap under their value, headers wrap, and a table still too
wide for a smaller window scrolls inside its own box.
"""

from __future__ import annotations

from html import escape

from h2r_bench.leaderboard.plot import split_plot
from h2r_bench.leaderboard.present import (MODE_TITLES, board_order, empty_columns, mode_tables, params_text,
                                           shown_tags)
from h2r_bench.leaderboard.table import (COLUMNS, NOTES, Cell, Entry, SplitBoard, fmt_signed, fmt_value, higher_is_better,
                                         ranking_rule)
from h2r_bench.metrics.registry import METRICS

_CSS = """
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",sans-serif;margin:1rem auto;max-width:84rem;padding:0 1rem;
color:#1b1f24;background:#fff}
h1{font-size:1.4rem;margin:0 0 .2rem}
h2{font-size:1.15rem;margin:.6rem 0 .1rem}
h3{font-size:1rem;margin:0}
header p{margin:0;color:#444}
.tablehead{display:flex;flex-wrap:wrap;align-items:baseline;gap:.3rem 1rem;margin-top:.8rem}
.tablehead button{font:inherit;font-size:12px;color:#1f4f99;background:#f3f6fb;border:1px solid #c9d6ea;
border-radius:3px;padding:.05rem .45rem;cursor:pointer}
.fold-na .na-all{display:none}
details.legend{margin:1.5rem 0;border-top:1px solid #ccd;padding-top:.6rem}
details.legend summary{cursor:pointer;font-weight:600}
details.legend ul{padding-left:1.2rem;color:#444}
code{background:#f3f4f6;padding:0 .25rem;border-radius:3px;overflow-wrap:anywhere}
nav[role=tablist]{display:flex;flex-wrap:wrap;gap:.25rem;border-bottom:1px solid #ccd;margin-top:.6rem}
nav button{font:inherit;border:1px solid #ccd;border-bottom:none;background:#f6f7f9;padding:.35rem .8rem;
cursor:pointer;border-radius:4px 4px 0 0}
nav button[aria-selected=true]{background:#fff;font-weight:600;position:relative;top:1px}
table{border-collapse:collapse;width:100%;margin-top:.4rem;font-size:13px}
th,td{padding:.3rem .35rem;border-bottom:1px solid #e3e5e8;text-align:right;vertical-align:top}
td{white-space:nowrap}
th{vertical-align:bottom}
th:nth-child(2),td:nth-child(2){text-align:left;white-space:normal;overflow-wrap:anywhere;min-width:7rem}
th button{font:inherit;font-weight:600;background:none;border:none;cursor:pointer;padding:0;text-align:inherit}
th[aria-sort=ascending] button::after{content:" \\25B4"}
th[aria-sort=descending] button::after{content:" \\25BE"}
.ci,.parts{display:block;white-space:normal;color:#667;font-size:11px}
.na{color:#999}
.tag{color:#667;font-size:.85em;white-space:nowrap}
.params{color:#444}
.meta{color:#555;margin:0}
.note{color:#7a4b00;margin:.2rem 0}
.scroll{overflow-x:auto;max-width:100%}
figure.plot{margin:.8rem 0}
figure.plot svg{max-width:100%;height:auto;font-size:11px}
figure.plot .axis{stroke:#667}
figure.plot .grid{stroke:#e3e5e8}
figure.plot .lead{stroke:#ccd}
figure.plot .title{font-weight:600}
figcaption{color:#555;font-size:.9em}
"""

_JS = r"""
"use strict";
function cellValue(row, idx) { return row.cells[idx].dataset.value; }
function sortTable(table, key, dir) {
  const heads = Array.from(table.tHead.rows[0].cells);
  const idx = heads.findIndex(th => th.dataset.key === key);
  if (idx < 0) return false;
  const th = heads[idx];
  const numeric = th.dataset.type === "num";
  const sign = dir === "desc" ? -1 : 1;
  const body = table.tBodies[0];
  const rows = Array.from(body.rows);
  rows.sort((a, b) => {
    const va = cellValue(a, idx), vb = cellValue(b, idx);
    const ma = va === "", mb = vb === "";
    let c = 0;
    if (ma || mb) c = ma === mb ? 0 : (ma ? 1 : -1);  // n/a last, whatever the direction
    else c = sign * (numeric ? parseFloat(va) - parseFloat(vb) : va.localeCompare(vb));
    return c || (parseInt(a.dataset.order, 10) - parseInt(b.dataset.order, 10));
  });
  rows.forEach(r => body.appendChild(r));
  heads.forEach(h => h.removeAttribute("aria-sort"));
  th.setAttribute("aria-sort", dir === "desc" ? "descending" : "ascending");
  table.dataset.sortKey = key;
  table.dataset.sortDir = dir;
  return true;
}
function sortTables(panel, key, dir) {  // every mode's table of a split, by the same column
  let any = false;
  panel.querySelectorAll("table").forEach(t => { any = sortTable(t, key, dir) || any; });
  return any;
}
function panels() { return Array.from(document.querySelectorAll("section[data-split]")); }
function activePanel() { return panels().find(s => !s.hidden) || null; }
function showTab(split) {
  const ps = panels();
  if (!ps.some(p => p.dataset.split === split)) split = ps.length ? ps[0].dataset.split : null;
  ps.forEach(p => { p.hidden = p.dataset.split !== split; });
  document.querySelectorAll("nav button[data-tab]").forEach(b => {
    b.setAttribute("aria-selected", String(b.dataset.tab === split));
  });
  return split;
}
function writeHash() {
  const p = activePanel();
  const t = p ? p.querySelector("table") : null;
  const q = new URLSearchParams();
  if (p) q.set("tab", p.dataset.split);
  if (t && t.dataset.sortKey) { q.set("sort", t.dataset.sortKey); q.set("dir", t.dataset.sortDir); }
  history.replaceState(null, "", "#" + q.toString().replace(/%2F/g, "/"));
}
function defaultDir(th) {
  return th.dataset.type === "num" && th.dataset.better === "higher" ? "desc" : "asc";
}
function onHeaderClick(ev) {
  const th = ev.currentTarget.closest("th");
  const table = th.closest("table");
  const key = th.dataset.key;
  const dir = table.dataset.sortKey === key ? (table.dataset.sortDir === "asc" ? "desc" : "asc") : defaultDir(th);
  sortTables(th.closest("section"), key, dir);
  writeHash();
}
function applyHash() {
  const q = new URLSearchParams(location.hash.replace(/^#/, ""));
  showTab(q.get("tab"));
  const p = activePanel(), key = q.get("sort");
  const th = p && key ? p.querySelector(`th[data-key="${CSS.escape(key)}"]`) : null;
  if (th) sortTables(p, key, q.get("dir") === "desc" || q.get("dir") === "asc" ? q.get("dir") : defaultDir(th));
}
function toggleColumns(ev) {  // the columns n/a on every row of one table: folded, or shown
  const b = ev.currentTarget, table = document.getElementById(b.getAttribute("aria-controls"));
  const show = b.getAttribute("aria-expanded") !== "true";
  table.classList.toggle("fold-na", !show);
  b.setAttribute("aria-expanded", String(show));
  b.textContent = (show ? "hide " : "show ") + b.dataset.columns;
}
document.querySelectorAll("th button").forEach(b => b.addEventListener("click", onHeaderClick));
document.querySelectorAll("button[data-columns]").forEach(b => b.addEventListener("click", toggleColumns));
document.querySelectorAll("nav button[data-tab]").forEach(b => b.addEventListener("click", () => {
  showTab(b.dataset.tab); writeHash();
}));
window.addEventListener("hashchange", applyHash);
applyHash();
document.body.dataset.ready = "1";
"""

_CSP = "default-src 'none'; style-src 'unsafe-inline'; script-src 'unsafe-inline'; img-src data:"


_NOSCRIPT = "<noscript><style>.fold-na .na-all{display:table-cell}.tablehead button{display:none}</style></noscript>"


def _th(key: str, title: str, kind: str, better: str | None = None, folded: bool = False) -> str:
    attrs = f' data-key="{key}" data-type="{kind}"' + (f' data-better="{better}"' if better else "")
    attrs += ' class="na-all"' if folded else ""
    return f'<th scope="col"{attrs}><button type="button">{escape(title)}</button></th>'


def _num_td(cell, decimals: int, folded: bool = False) -> str:
    if cell.value is None:
        title = f' title="{escape(cell.reason)}"' if cell.reason else ""
        return f'<td data-value="" class="na{" na-all" if folded else ""}"{title}>n/a</td>'
    text = fmt_value(cell, decimals)
    ci = ""
    if cell.ci95 is not None:  # wraps after the comma where the column is narrow
        ci = (f' <span class="ci">[{fmt_value(Cell(cell.ci95[0]), decimals)}, '
              f'{fmt_value(Cell(cell.ci95[1]), decimals)}]</span>')
    parts = f'<span class="parts">{escape(cell.label).replace("+", "+<wbr>")}</span>' if cell.label else ""
    return f'<td data-value="{cell.value!r}">{escape(text)}{ci}{parts}</td>'


def _method_td(e: Entry) -> str:
    method = escape(e.method)
    if e.url:
        method = f'<a href="{escape(e.url, quote=True)}" rel="nofollow noopener">{method}</a>'
    params = params_text(e.params)
    if params:  # "name (params)"
        method += f' <span class="params">({escape(params)})</span>'
    if e.paper:
        method += f' <a class="tag" href="{escape(e.paper, quote=True)}" rel="nofollow noopener">paper</a>'
    for tag in shown_tags(e):
        method += f' <span class="tag">{escape(tag)}</span>'
    title = f' title="{escape(e.notes, quote=True)}"' if e.notes else ""
    return f'<td data-value="{escape(e.method.lower(), quote=True)}"{title}>{method}</td>'


def _table(entries: list[Entry], table_id: str) -> str:
    """One mode's table, headed by its title and, when some columns are n/a on every row, the toggle that shows them."""
    folded = set(empty_columns(entries))
    heads = [_th("rank", "#", "num", "lower"), _th("method", "Method", "text")]
    for name, title, _ in COLUMNS:
        better = "higher" if higher_is_better(name) else "lower"
        heads.append(_th(name, f"{title} {'↑' if better == 'higher' else '↓'}", "num", better, name in folded))
    rows = []
    for order, e in enumerate(entries):
        rank = "" if e.rank is None else str(e.rank)
        cells = [f'<td data-value="{rank}">{rank or "–"}</td>', _method_td(e),
                 *(_num_td(e.cells[name], decimals, name in folded) for name, _, decimals in COLUMNS)]
        rows.append(f'<tr data-order="{order}" data-method="{escape(e.method, quote=True)}" '
                    f'data-mode="{escape(e.mode)}">{"".join(cells)}</tr>')
    mode = entries[0].mode
    toggle = ""
    if folded:
        names = ", ".join(METRICS[n].label for n, _, _ in COLUMNS if n in folded)
        columns = f"{len(folded)} column{'s' if len(folded) > 1 else ''} n/a on every row ({names})"
        toggle = (f'<button type="button" aria-controls="{table_id}" aria-expanded="false" '
                  f'data-columns="{escape(columns, quote=True)}">show {escape(columns)}</button>')
    fold = ' class="fold-na"' if folded else ""
    return (f'<div class="tablehead"><h3>{escape(MODE_TITLES.get(mode, mode))}</h3>{toggle}</div>\n'
            f'<div class="scroll"><table id="{table_id}"{fold} data-mode="{escape(mode)}">'
            f'<thead><tr>{"".join(heads)}</tr></thead>\n'
            "<tbody>\n" + "\n".join(rows) + "\n</tbody></table></div>\n")


def _panel(b: SplitBoard, index: int) -> str:
    label = b.label or b.split
    tables = "".join(_table(entries, f"t{index}-{mode}") for mode, entries in mode_tables(b))
    return (
        f'<section role="tabpanel" data-split="{escape(label, quote=True)}">\n'
        f'<h2>{escape(label)}</h2>\n'
        f'<p class="meta">{b.num_clips} clips, manifest <code>{escape(b.manifest_hash)}</code>. '
        f'<strong>{escape(ranking_rule(b.rank_by))}</strong> # is the rank within the mode.</p>\n'
        + tables
        + _gaps(b)
        + "".join(f'<p class="note">{_md_to_html(n)}</p>\n' for n in b.notes)
        + split_plot(b) + "\n"
        "</section>"
    )


def _gaps(b: SplitBoard) -> str:
    """The generalization gap under an unseen split's tables (each method's unseen minus seen), or ""."""
    if not b.gaps:
        return ""
    seen = b.split.rsplit("/", 1)[0] + "/seen"
    keys = list(b.rank_by)
    head = "".join(f"<th>Δ {escape(METRICS[k].label)}</th>" for k in keys)
    rows = "".join(f"<tr><td>{escape(g.method)}</td><td>{escape(g.mode)}</td>"
                   + "".join(f'<td class="num">{fmt_signed(g.values[k], METRICS[k].decimals)}</td>' for k in keys)
                   + "</tr>" for g in b.gaps)
    return (f'<h3>Generalization gap: {escape(b.split)} minus {escape(seen)}</h3>\n'
            f'<div class="scroll"><table class="gaps"><thead><tr><th>Method</th><th>Mode</th>{head}</tr></thead>'
            f"<tbody>{rows}</tbody></table></div>\n<p class=\"note\">Negative: the method does worse in kitchens it "
            "never saw in training.</p>\n")


def _md_to_html(note: str) -> str:
    """The NOTES use only `code`, **bold** and *italics*."""
    import re

    text = escape(note)
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
    text = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", text)
    return re.sub(r"\*([^*]+)\*", r"<em>\1</em>", text)


def render_html(boards: list[SplitBoard]) -> str:
    boards = board_order(boards)  # the main split first: the default tab
    tabs = "".join(
        f'<button type="button" role="tab" data-tab="{escape(b.label or b.split, quote=True)}" '
        f'aria-selected="{"true" if i == 0 else "false"}">{escape(b.label or b.split)}</button>'
        for i, b in enumerate(boards)
    )
    notes = "".join(f"<li>{_md_to_html(n)}</li>" for n in (ranking_rule(), *NOTES))
    body = "\n".join(_panel(b, i) for i, b in enumerate(boards)) if boards else "<p>No submissions yet.</p>"
    return f"""<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{_CSP}">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>h2r-bench leaderboard</title>
<style>{_CSS}</style>
{_NOSCRIPT}
</head>
<body>
<header>
<h1>h2r-bench leaderboard</h1>
<p>Built by <code>h2r-bench leaderboard build</code> from the validated submissions in
<code>leaderboard/submissions/</code>: a tab per split, a table per mode. Click a column header to sort (the URL keeps
tab and sort, e.g. <code>#tab=sim-h2r/tiny&amp;sort=psnr&amp;dir=desc</code>); ↑ higher is better, ↓ lower is better.
How to read it: the legend below the tables.</p>
</header>
<nav role="tablist">{tabs}</nav>
{body}
<details class="legend"><summary>Legend: the ranking rule, intervals, n/a, tiers and what each metric is</summary>
<ul>{notes}</ul>
</details>
<script>{_JS}</script>
</body>
</html>
"""
