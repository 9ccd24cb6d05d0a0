"""The Markdown that pdg_pin's reports are written in, as HTML.

A small renderer of exactly what ``report.md`` uses: ``#`` headings, pipe tables (``\\|``
inside a cell), ``-`` lists, paragraphs, images on a line of their own, ``**bold**``,
``*italic*``, ```code``` and backslash escapes (``\\#``, ``\\[``: the character itself).
Everything else is shown as text, escaped. An image is drawn only from a file given to
:func:`markdown_html` (inlined) or a relative path: a page never loads anything from a
remote host (an image at ``http://...`` is shown as its text).
"""

from __future__ import annotations

import base64
import re
from collections.abc import Mapping

_IMAGE = re.compile(r"^!\[(?P<alt>.*)\]\((?P<src>[^)\s]+)\)$")
_CELL_SPLIT = re.compile(r"(?<!\\)\|")
_SEPARATOR = re.compile(r"^\|(\s*:?-+:?\s*\|)+$")
#: Image types by file suffix, for data URIs.
_MIME = {".png": "image/png", ".svg": "image/svg+xml", ".jpg": "image/jpeg", ".jpeg": "image/jpeg"}
#: A backslash escape of CommonMark: a backslash before an ASCII punctuation character.
_BACKSLASH_ESCAPE = re.compile(r"\\([!-/:-@\[-`{-~])")
#: A source with a scheme (``http:``, ``file:``, ``javascript:``) or a host (``//host``).
_NOT_RELATIVE = re.compile(r"^(?:[A-Za-z][A-Za-z0-9+.-]*:|[\\/]{2})")
#: Stands in the text for an escaped character until the formatting is done.
_HELD = "\ue000"


def escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def text_of(markdown: str) -> str:
    """The text a line of Markdown shows with its backslash escapes undone (no formatting)."""
    return _BACKSLASH_ESCAPE.sub(r"\1", markdown)


def inline(text: str) -> str:
    """One line of Markdown text as HTML: escaped, with code, bold, italic and backslash
    escapes (an escaped character is never formatting)."""
    held: list[str] = []

    def hold(found: re.Match[str]) -> str:
        held.append(found.group(1))
        return _HELD

    html = escape(_BACKSLASH_ESCAPE.sub(hold, text.replace(_HELD, "\ufffd")))
    html = re.sub(r"`([^`]+)`", r"<code>\1</code>", html)
    html = re.sub(r"\*\*(\S(?:.*?\S)?)\*\*", r"<strong>\1</strong>", html)
    html = re.sub(r"(?<![\w*])\*(\S(?:.*?\S)?)\*(?![\w*])", r"<em>\1</em>", html)
    characters = iter(held)
    return re.sub(_HELD, lambda _: escape(next(characters)), html)


def _cells(row: str) -> list[str]:
    body = row.strip()
    body = body.removeprefix("|")
    body = body[:-1] if body.endswith("|") and not body.endswith("\\|") else body
    return [inline(cell.strip().replace("\\|", "|")) for cell in _CELL_SPLIT.split(body)]


def _table(rows: list[str]) -> str:
    header, body = rows[0], [r for r in rows[1:] if not _SEPARATOR.match(r.replace(" ", ""))]
    head = "".join(f"<th>{c}</th>" for c in _cells(header))
    lines = ["<table>", f"<thead><tr>{head}</tr></thead>", "<tbody>"]
    lines += ["<tr>" + "".join(f"<td>{c}</td>" for c in _cells(r)) + "</tr>" for r in body]
    return "\n".join([*lines, "</tbody>", "</table>"])


def _image(alt: str, src: str, images: Mapping[str, bytes]) -> str:
    """An <img>: the file's bytes inlined as a data URI when given, else a link to a
    relative path; anything else (a remote or ``file:`` address) as text."""
    data = images.get(src)
    if data is None and _NOT_RELATIVE.match(src):
        return f"<p>{inline(f'![{alt}]({src})')}</p>"
    suffix = src[src.rfind(".") :].lower() if "." in src else ""
    if data is not None and suffix in _MIME:
        src = f"data:{_MIME[suffix]};base64,{base64.b64encode(data).decode('ascii')}"
    return f'<p><img alt="{escape(text_of(alt))}" src="{escape(src)}"></p>'


def markdown_html(text: str, *, images: Mapping[str, bytes] | None = None) -> str:
    """HTML of ``text``; an image whose file name is a key of ``images`` is inlined."""
    images = images or {}
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i].rstrip()
        if not line.strip():
            i += 1
            continue
        block = [line]
        if line.startswith("#"):
            level = min(len(line) - len(line.lstrip("#")), 6)
            out.append(f"<h{level}>{inline(line[level:].strip())}</h{level}>")
            i += 1
            continue
        kind = (
            "table"
            if line.startswith("|")
            else "list"
            if line.startswith("- ")
            else "image"
            if _IMAGE.match(line)
            else "p"
        )
        i += 1
        while kind in ("table", "list", "p") and i < len(lines) and lines[i].strip():
            nxt = lines[i].rstrip()
            if (kind == "table") != nxt.startswith("|") or (kind == "list") != nxt.startswith("- "):
                break
            if kind == "p" and (nxt.startswith("#") or _IMAGE.match(nxt)):
                break
            block.append(nxt)
            i += 1
        if kind == "table":
            out.append(_table(block))
        elif kind == "list":
            out.append("<ul>\n" + "\n".join(f"<li>{inline(b[2:])}</li>" for b in block) + "\n</ul>")
        elif kind == "image":
            found = _IMAGE.match(line)
            assert found is not None
            out.append(_image(found["alt"], found["src"], images))
        else:
            out.append(f"<p>{inline(' '.join(block))}</p>")
    return "\n".join(out)
