"""A `Report` as ONE self-contained HTML page: plotly.js and every style inline, no network needed.

Each figure is a plotly figure (zoom, pan, hover values) in a `<div class="figure">`; slap events are
vertical dotted lines on the crank-angle figures; tables are plain HTML, a parameter that differs from
the preset has class `differs`. plotly is imported here only (piston-vib report).
"""

from __future__ import annotations

import html
import json
import math

from piston_vib_ros.report.content import Figure, Report, Table

_STYLE = """
body { font-family: sans-serif; margin: 1.5em; color: #222; max-width: 1200px; }
h1 { font-size: 1.5em; } h2 { font-size: 1.15em; margin-top: 1.5em; }
table { border-collapse: collapse; margin: 0.5em 0 1em; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 2px 8px; text-align: left; }
tr.differs td { background: #fff3b0; font-weight: bold; }
.warning { background: #ffe0e0; border-left: 4px solid #c00; padding: 4px 8px; margin: 4px 0; }
.note { color: #555; font-style: italic; margin: 2px 0 1em; }
.figure { margin-bottom: 0.5em; }
"""


def _figure_html(fig: Figure, index: int) -> str:
    import plotly.graph_objects as go

    pf = go.Figure()
    for tr in fig.traces:
        if tr.mode == "bars":
            err = None if tr.error is None else {"type": "data", "array": _nan_to_none(tr.error.tolist())}
            pf.add_trace(go.Bar(x=tr.categories, y=_nan_to_none(tr.y.tolist()), name=tr.name, error_y=err))
            continue
        pf.add_trace(go.Scatter(x=tr.x.tolist(), y=_nan_to_none(tr.y.tolist()), name=tr.name, mode=tr.mode,
                                connectgaps=False))  # fmt: skip
    for x in fig.events_x:
        pf.add_vline(x=x, line_dash="dot", line_color="red")
    if fig.events_x:
        pf.add_trace(go.Scatter(x=[None], y=[None], mode="lines", name="slap", line={"color": "red", "dash": "dot"}))
    pf.update_layout(title=fig.title, xaxis_title=fig.x_label, yaxis_title=fig.y_label, height=380,
                     margin={"l": 60, "r": 20, "t": 50, "b": 50}, template="plotly_white")  # fmt: skip
    div = pf.to_html(full_html=False, include_plotlyjs=False, div_id=f"figure-{index}", config={"responsive": True})
    note = f'<p class="note">{html.escape(fig.note)}</p>' if fig.note else ""
    return f'<div class="figure" data-figure="{index}">{div}</div>{note}'


def _nan_to_none(values: list[float]) -> list[float | None]:
    return [None if (isinstance(v, float) and not math.isfinite(v)) else v for v in values]


def _table_html(table: Table) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in table.header)
    body = []
    for i, row in enumerate(table.rows):
        cls = ' class="differs"' if i < len(table.highlight) and table.highlight[i] else ""
        body.append(f"<tr{cls}>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>")
    note = f'<p class="note">{html.escape(table.note)}</p>' if table.note else ""
    return f"<h2>{html.escape(table.title)}</h2>{note}<table><tr>{head}</tr>{''.join(body)}</table>"


def render(report: Report) -> str:
    """The whole page."""
    from plotly.offline import get_plotlyjs

    parts = [f"<h1>{html.escape(report.title)}</h1>", f"<p>source: <code>{html.escape(report.source)}</code></p>"]
    if report.warnings:
        parts.append("<h2>Validity warnings</h2>")
        parts += [f'<div class="warning">{html.escape(w)}</div>' for w in report.warnings]
    else:
        parts.append('<p class="note">no validity warning</p>')
    parts += [f'<p class="note">{html.escape(n)}</p>' for n in report.notes]
    tables = list(report.tables)
    if tables and tables[0].title.startswith("Slap events"):
        parts.append(_table_html(tables.pop(0)))
    parts.append(f"<h2>Figures ({len(report.figures)})</h2>")
    parts += [_figure_html(fig, i) for i, fig in enumerate(report.figures)]
    parts += [_table_html(t) for t in tables]
    meta = json.dumps({"kind": report.kind, "figures": len(report.figures)})
    return (
        '<!DOCTYPE html>\n<html><head><meta charset="utf-8">'
        f"<title>{html.escape(report.title)}</title><style>{_STYLE}</style>"
        f'<script type="text/javascript">{get_plotlyjs()}</script>'
        f'<script type="application/json" id="report-meta">{meta}</script>'
        "</head><body>" + "\n".join(parts) + "</body></html>\n"
    )
