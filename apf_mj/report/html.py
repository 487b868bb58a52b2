"""``report.html``: the report's markdown (:mod:`.markdown`) as one page to look at in a browser.

The page holds the same text and tables as ``report.md``, its figures (``<img>``, relative links
to the PNGs beside it) and the failure videos playing inline (``<video controls>``, relative
links into ``videos/``), a list of the sections at the top and a small inline stylesheet:
nothing is loaded from elsewhere (no script, no web font, no CDN).

:func:`markdown_html` converts the markdown this package writes, not any markdown: headings
(``#`` to ``###``), paragraphs, ``- `` lists, pipe tables, ``*caption*`` lines, an image alone
on its line (``![title](file.png)``: a figure), inline ``code``, ``**bold**`` and links. A list
whose every item is one link to an ``.mp4`` becomes a grid of videos. Every text is escaped; a
link that is not relative (a scheme, ``/`` or ``//`` first) stays text.
"""

from __future__ import annotations

import re
from html import escape

__all__ = ["STYLE", "markdown_html"]

#: The page's stylesheet (system fonts only).
STYLE = """
:root { color-scheme: light; --rule: #d0d7de; --soft: #f6f8fa; --ink: #1f2328; --dim: #59636e; }
* { box-sizing: border-box; }
body { margin: 0; font: 15px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, "Noto Sans",
  "DejaVu Sans", sans-serif; color: var(--ink); background: #fff; }
main { max-width: 1400px; margin: 0 auto; padding: 1.5rem 1.5rem 4rem; }
h1 { font-size: 1.7rem; margin: 0 0 .6rem; }
h2 { font-size: 1.3rem; margin: 2.2rem 0 .6rem; padding-bottom: .25rem;
  border-bottom: 1px solid var(--rule); }
h3 { font-size: 1.05rem; margin: 1.6rem 0 .4rem; }
code { font: .88em/1.3 ui-monospace, "DejaVu Sans Mono", Menlo, Consolas, monospace;
  background: var(--soft); padding: .05em .3em; border-radius: 4px; }
nav { margin: .4rem 0 1.2rem; padding: .5rem .8rem; background: var(--soft);
  border: 1px solid var(--rule); border-radius: 6px; font-size: .92rem; }
nav a { margin-right: 1rem; white-space: nowrap; }
a { color: #0969da; }
.table { overflow-x: auto; margin: .6rem 0 1rem; }
table { border-collapse: collapse; font-size: .86rem; font-variant-numeric: tabular-nums; }
th, td { border: 1px solid var(--rule); padding: .3rem .55rem; text-align: left;
  vertical-align: top; }
thead th { background: var(--soft); position: sticky; top: 0; }
tbody tr:nth-child(even) td { background: #fbfcfd; }
td { white-space: nowrap; }
p, ul { max-width: 110ch; }
figure { margin: .8rem 0 1.4rem; }
figure img { display: block; max-width: 100%; height: auto; border: 1px solid var(--rule);
  border-radius: 4px; }
.caption { color: var(--dim); font-size: .9rem; margin-top: -.6rem; }
.videos { display: grid; grid-template-columns: repeat(auto-fill, minmax(340px, 1fr));
  gap: 1rem; margin: .8rem 0; }
.videos figure { margin: 0; }
.videos video { display: block; width: 100%; height: auto; background: #000;
  border-radius: 4px; }
figcaption { font-size: .88rem; color: var(--dim); margin-top: .3rem; }
"""

_HEADING = re.compile(r"(#{1,3}) (.*)")
_IMAGE_LINE = re.compile(r"!\[([^\]]*)\]\(([^)\s]+)\)")
_VIDEO_ITEM = re.compile(r"\[([^\]]+)\]\(([^)\s]+\.mp4)\)")
_LINK = re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)")
_BOLD = re.compile(r"\*\*(.+?)\*\*")
_CAPTION = re.compile(r"\*[^*].*\*")
_SCHEME = re.compile(r"[A-Za-z][A-Za-z0-9+.-]*:")


def _relative(url: str) -> bool:
    """A link into the report's folder: no scheme, not from the root, not protocol-relative."""
    return not (_SCHEME.match(url) or url.startswith("/") or url.startswith("\\"))


def _link(m: re.Match) -> str:
    text, url = m[1], m[2]  # both escaped already
    return f'<a href="{url}">{text}</a>' if _relative(url) else m[0]


def _spans(text: str) -> str:
    """Links and bold in escaped text."""
    return _BOLD.sub(r"<strong>\1</strong>", _LINK.sub(_link, text))


def _inline(text: str) -> str:
    """Escaped text with ``code``, links and **bold**."""
    if text.count("`") % 2:
        return _spans(escape(text))
    parts = text.split("`")
    return "".join(
        f"<code>{escape(p)}</code>" if i % 2 else _spans(escape(p)) for i, p in enumerate(parts)
    )


def _slug(text: str, seen: set[str]) -> str:
    base = re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"
    slug, n = base, 1
    while slug in seen:
        n += 1
        slug = f"{base}-{n}"
    seen.add(slug)
    return slug


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _table(lines: list[str]) -> str:
    head, body = lines[0], [x for x in lines[1:] if not re.fullmatch(r"\|(-+\|)+", x.strip())]
    out = ['<div class="table"><table>', "<thead><tr>"]
    out += [f"<th>{_inline(c)}</th>" for c in _cells(head)]
    out.append("</tr></thead><tbody>")
    for row in body:
        out.append("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in _cells(row)) + "</tr>")
    out.append("</tbody></table></div>")
    return "\n".join(out)


def _list(items: list[str]) -> str:
    videos = [_VIDEO_ITEM.fullmatch(x) for x in items]
    if all(videos) and all(_relative(m[2]) for m in videos if m):
        out = ['<div class="videos">']
        for m in videos:
            assert m is not None
            src, caption = escape(m[2]), _inline(m[1])
            out.append(
                f'<figure><video controls preload="metadata" src="{src}"></video>'
                f'<figcaption><a href="{src}">{caption}</a></figcaption></figure>'
            )
        return "\n".join([*out, "</div>"])
    return "<ul>\n" + "\n".join(f"<li>{_inline(x)}</li>" for x in items) + "\n</ul>"


def _image(m: re.Match) -> str:
    title, src = escape(m[1]), escape(m[2])
    if not _relative(m[2]):
        return f"<p>{_inline(m[0])}</p>"
    return f'<figure><img src="{src}" alt="{title}"></figure>'


def _run(lines: list[str], i: int, test) -> int:
    """The index past the lines from ``i`` on that pass ``test``."""
    while i < len(lines) and test(lines[i]):
        i += 1
    return i


def _starts_block(line: str) -> bool:
    return bool(
        line.startswith(("|", "- "))
        or _HEADING.fullmatch(line)
        or _IMAGE_LINE.fullmatch(line.strip())
    )


def _blocks(lines: list[str]):
    """The markdown's blocks: (kind, lines), kind one of heading, table, list, image,
    caption, paragraph."""
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        if not line:
            i += 1
            continue
        if line.startswith("|"):
            kind, j = "table", _run(lines, i, lambda x: x.startswith("|"))
        elif line.startswith("- "):
            kind, j = "list", _run(lines, i, lambda x: x.startswith("- "))
        elif _HEADING.fullmatch(line) or _IMAGE_LINE.fullmatch(line) or _CAPTION.fullmatch(line):
            kind, j = "heading" if line.startswith("#") else "one", i + 1
        else:  # a paragraph: up to a blank line or another block
            kind, j = "paragraph", _run(lines, i + 1, lambda x: x.strip() and not _starts_block(x))
        if kind == "one":
            kind = "image" if _IMAGE_LINE.fullmatch(line) else "caption"
        yield kind, [x.strip() for x in lines[i:j]]
        i = j


def markdown_html(text: str) -> str:
    """The page of the report's markdown ``text`` (see the module docstring); its title is the
    first heading's."""
    body: list[str] = []
    sections: list[tuple[str, str]] = []
    seen: set[str] = set()
    title = "apf-mj report"
    for kind, lines in _blocks(text.splitlines()):
        if kind == "heading":
            m = _HEADING.fullmatch(lines[0])
            assert m is not None
            level, words = len(m[1]), m[2]
            slug = _slug(words, seen)
            if level == 1 and title == "apf-mj report":
                title = words
            if level == 2:
                sections.append((slug, words))
            body.append(f'<h{level} id="{slug}">{_inline(words)}</h{level}>')
        elif kind == "table":
            body.append(_table(lines))
        elif kind == "list":
            body.append(_list([x[2:] for x in lines]))
        elif kind == "image":
            m = _IMAGE_LINE.fullmatch(lines[0])
            assert m is not None
            body.append(_image(m))
        elif kind == "caption":
            body.append(f'<p class="caption">{_inline(lines[0][1:-1])}</p>')
        else:
            body.append(f"<p>{_inline(' '.join(lines))}</p>")
    if sections:
        nav = " ".join(f'<a href="#{s}">{_inline(w)}</a>' for s, w in sections)
        at = 1 if body and body[0].startswith("<h1") else 0
        body.insert(at, f"<nav>{nav}</nav>")
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        '<link rel="icon" href="data:,">\n'
        f"<title>{escape(title)}</title>\n<style>{STYLE}</style>\n</head>\n"
        "<body>\n<main>\n" + "\n".join(body) + "\n</main>\n</body>\n</html>\n"
    )
