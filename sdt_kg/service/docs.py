"""An offline ``/docs`` page: the OpenAPI schema rendered as plain HTML (no script, no CDN)."""
from __future__ import annotations

import json
from html import escape
from typing import Any

__all__ = ["docs_page"]

_STYLE = """body{font-family:system-ui,sans-serif;max-width:60rem;margin:2rem auto;padding:0 1rem;color:#222}
h2{border-bottom:1px solid #ccc;padding-bottom:.2rem}section{margin:1.2rem 0;padding:.6rem 1rem;background:#f7f7f7;
border-radius:6px}.m{font-weight:bold;font-family:monospace;padding:.1rem .4rem;border-radius:4px;color:#fff}
.get{background:#2a7}.post{background:#27c}.put{background:#c82}.delete{background:#c33}code,pre{font-family:monospace}
pre{background:#fff;padding:.5rem;overflow:auto;font-size:.85em}table{border-collapse:collapse}td,th{padding:.2rem .6rem;
text-align:left;border-bottom:1px solid #ddd}"""


def _schema_name(schema: dict[str, Any]) -> str:
    ref = schema.get("$ref", "")
    return ref.rsplit("/", 1)[-1] if ref else schema.get("type", "")


def docs_page(spec: dict[str, Any]) -> str:
    """HTML listing every path and method of ``spec`` with its parameters, bodies, responses and models."""
    info = spec.get("info", {})
    out = [f"<!doctype html><html lang=en><head><meta charset=utf-8><title>{escape(info.get('title', 'API'))} — docs"
           f"</title><style>{_STYLE}</style></head><body>",
           f"<h1>{escape(info.get('title', 'API'))} <small>{escape(str(info.get('version', '')))}</small></h1>",
           f"<p>{escape(info.get('description', ''))}</p>",
           "<p>The machine-readable schema is at <a href=\"/openapi.json\">/openapi.json</a>.</p><h2>Endpoints</h2>"]
    for path, ops in spec.get("paths", {}).items():
        for method, op in ops.items():
            if method not in ("get", "post", "put", "delete", "patch"):
                continue
            out.append(f"<section id=\"{escape(method + path)}\"><h3><span class=\"m {method}\">{method.upper()}</span> "
                       f"<code class=path>{escape(path)}</code></h3><p>{escape(op.get('summary', ''))}</p>")
            params = op.get("parameters", [])
            if params:
                out.append("<table><tr><th>parameter</th><th>in</th><th>required</th><th>type</th><th>about</th></tr>")
                for p in params:
                    out.append(f"<tr><td><code>{escape(p.get('name', ''))}</code></td><td>{escape(p.get('in', ''))}</td>"
                               f"<td>{'yes' if p.get('required') else 'no'}</td>"
                               f"<td>{escape(_schema_name(p.get('schema', {})))}</td>"
                               f"<td>{escape(p.get('description', ''))}</td></tr>")
                out.append("</table>")
            body = op.get("requestBody", {}).get("content", {})
            if body:
                kinds = ", ".join(f"<code>{escape(k)}</code>"
                                  + (f" ({escape(_schema_name(v.get('schema', {})))})" if v.get("schema") else "")
                                  for k, v in body.items())
                out.append(f"<p>Body: {kinds}</p>")
            resp = op.get("responses", {})
            if resp:
                items = []
                for code, r in resp.items():
                    content = r.get("content", {})
                    models = {_schema_name(v.get("schema", {})) for v in content.values() if v.get("schema")}
                    what = ", ".join(sorted(m for m in models if m)) or ", ".join(content) or ""
                    items.append(f"<li><b>{escape(str(code))}</b> {escape(r.get('description', ''))}"
                                 + (f" — <code>{escape(what)}</code>" if what else "") + "</li>")
                out.append("<ul>" + "".join(items) + "</ul>")
            out.append("</section>")
    schemas = spec.get("components", {}).get("schemas", {})
    if schemas:
        out.append("<h2>Models</h2>")
        for name, sch in schemas.items():
            out.append(f"<section id=\"model-{escape(name)}\"><h3>{escape(name)}</h3>"
                       f"<pre>{escape(json.dumps(sch, indent=1))}</pre></section>")
    out.append("</body></html>")
    return "\n".join(out)
