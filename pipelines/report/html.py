"""Render the self-contained HTML report (figures embedded as base64 PNG)."""
from __future__ import annotations

import base64
import html
from importlib import resources
from string import Template


def esc(x) -> str:
    return html.escape(str(x), quote=True)


def img_tag(png: bytes, alt: str) -> str:
    return f'<img alt="{esc(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode("ascii")}">'


def raw_img(data: bytes, mime: str, alt: str) -> str:
    return f'<img alt="{esc(alt)}" src="data:{mime};base64,{base64.b64encode(data).decode("ascii")}">'


def figure(png: bytes, alt: str, caption: str) -> str:
    return f"<figure>{img_tag(png, alt)}<figcaption>{esc(caption)}</figcaption></figure>"


def table(header, rows, num_cols=(), row_classes=None, nowrap_cols=()) -> str:
    out = ['<div class="tablewrap"><table><thead><tr>']
    out += [f"<th>{esc(h)}</th>" for h in header]
    out.append("</tr></thead><tbody>")
    for i, r in enumerate(rows):
        cls = f' class="{row_classes[i]}"' if row_classes and row_classes[i] else ""
        out.append(f"<tr{cls}>")
        for j, c in enumerate(r):
            td = '<td class="num">' if j in num_cols else ('<td class="nw">' if j in nowrap_cols else "<td>")
            out.append(f"{td}{c if isinstance(c, Raw) else esc(c)}</td>")
        out.append("</tr>")
    out.append("</tbody></table></div>")
    return "".join(out)


class Raw(str):
    """Already-escaped HTML inside a table cell."""


def page(*, mechanism: str, reasons, basis: str, version: str, generated: str, body: str, source=()) -> str:
    tpl = Template(resources.files("pipelines.report").joinpath("template.html").read_text(encoding="utf-8"))
    return tpl.substitute(mechanism=esc(mechanism), basis=esc(basis), version=esc(version),
                          generated=esc(generated),
                          source="\n".join(f'<p class="meta source">{esc(x)}</p>' for x in source),
                          reasons="\n".join(f"    <li>{esc(r)}</li>" for r in reasons), body=body)
