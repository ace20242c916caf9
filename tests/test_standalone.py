"""The repository stands on its own: no citation of documents a user's clone does not have, and
every relative link in the Markdown documentation (and every docs/ page a docstring points to)
resolves to a file, and to a heading of it when the link names one.

What a clone has is what git tracks (``git ls-files``); the project's internal documents (its
specification, its notes on the libraries, its issue tracker) are not among them, so code and
documentation state things themselves and cite docs/ pages or the literature instead.
"""

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# The forms a citation of an internal document takes. Spelt in pieces so that this file does not
# match itself.
_SPEC = "SP" + "EC"
FORBIDDEN = {
    "a path into the internal shared folder": re.compile(r"\.\./" + "shared"),
    "the specification's sections": re.compile(_SPEC + " §"),
    "the specification by name": re.compile(r"\b" + _SPEC + r"\b"),
    "the notes on the libraries": re.compile("FA" + "CTS"),
    "the thesis' sections (cite the thesis: 'thesis §')": re.compile(r"(?i)\bse" + r"ed §"),
    "an issue number (state what it asked for)": re.compile(r"(?i)\bis" + r"sue \d+"),
}
#: Dated notes on the project's history may name what they describe.
HISTORY_NOTES = frozenset({"docs/history.md"})
#: Documentation pages linked before they are written (none: every page exists).
PENDING_DOCS: frozenset[str] = frozenset()


def tracked() -> list[str]:
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError) as e:  # not a git checkout (an sdist): nothing to check
        pytest.skip(f"not a git checkout: {e}")
    return [f for f in out.splitlines() if (ROOT / f).is_file()]


def text_of(rel: str) -> str | None:
    try:
        return (ROOT / rel).read_text(encoding="utf-8")
    except UnicodeDecodeError:  # images, binary assets
        return None


def test_no_citation_of_internal_documents():
    found = []
    for rel in tracked():
        if rel in HISTORY_NOTES:
            continue
        text = text_of(rel)
        if text is None:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            for what, rx in FORBIDDEN.items():
                if rx.search(line):
                    found.append(f"{rel}:{n}: {what}: {line.strip()[:100]}")
    assert not found, "citations a clone cannot follow:\n" + "\n".join(found)


# ----------------------------------------------------------------------------- links
_FENCE = re.compile(r"^(```|~~~).*?^\1", re.S | re.M)
_CODE = re.compile(r"`[^`\n]*`")
_LINK = re.compile(r"!?\[[^\]\n]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HEADING = re.compile(r"^#{1,6}\s+(.+?)\s*#*\s*$", re.M)
_HTML_ID = re.compile(r"<a\s+(?:id|name)=\"([^\"]+)\"", re.I)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces → '-'."""
    h = re.sub(r"[`*]", "", heading)
    h = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", h)  # a link in a heading keeps its text
    return re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-")


def anchors(rel: str) -> set[str]:
    text = _FENCE.sub("", text_of(rel) or "")
    out, seen = set(), {}
    for h in _HEADING.findall(text):
        s = slug(h)
        n = seen.get(s, 0)
        out.add(s if n == 0 else f"{s}-{n}")
        seen[s] = n + 1
    out.update(_HTML_ID.findall(text))
    return out


def markdown_files() -> list[str]:
    files = tracked()
    return [f for f in files if f == "README.md" or (f.startswith("docs/") and f.endswith(".md"))]


def check_target(src: str, target: str, problems: list[str]) -> None:
    path, _, anchor = target.partition("#")
    if path:
        dest = ((ROOT / src).parent / path).resolve()
        root = ROOT.resolve()
        rel = dest.relative_to(root).as_posix() if dest.is_relative_to(root) else None
        if rel in PENDING_DOCS and not dest.exists():
            return
        if not dest.exists():
            problems.append(f"{src}: link to {target!r}: no such file")
            return
        if not anchor or dest.is_dir() or dest.suffix != ".md":
            return
        if anchor not in anchors(rel):
            problems.append(f"{src}: link to {target!r}: no heading with that anchor in {rel}")
    elif anchor and anchor not in anchors(src):
        problems.append(f"{src}: link to {target!r}: no heading with that anchor")


def test_relative_markdown_links_resolve():
    problems: list[str] = []
    files = markdown_files()
    assert "README.md" in files and "docs/README.md" in files
    for src in files:
        text = _CODE.sub("", _FENCE.sub("", text_of(src) or ""))
        for target in _LINK.findall(text):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # http:, https:, mailto:
                continue
            check_target(src, target, problems)
    assert not problems, "\n".join(problems)


def test_docs_pages_cited_by_the_code_exist():
    """A docstring's ``docs/<page>.md#<anchor>`` names an existing page and heading."""
    rx = re.compile(r"\bdocs/([\w-]+\.md)(#[\w-]+)?")
    problems: list[str] = []
    for rel in tracked():
        if rel.startswith("docs/") or rel == "README.md":
            continue
        text = text_of(rel)
        if text is None:
            continue
        for m in rx.finditer(text):
            page, anchor = f"docs/{m.group(1)}", (m.group(2) or "")[1:]
            if page in PENDING_DOCS | HISTORY_NOTES and not (ROOT / page).exists():
                continue
            if not (ROOT / page).exists():
                problems.append(f"{rel}: cites {m.group(0)}: no such page")
            elif anchor and anchor not in anchors(page):
                problems.append(f"{rel}: cites {m.group(0)}: no such heading")
    assert not problems, "\n".join(problems)


def test_the_checks_can_fail():
    """The link and citation checks catch what they are for (a check that cannot fail is no check)."""
    problems: list[str] = []
    check_target("docs/README.md", "nowhere.md", problems)
    check_target("docs/README.md", "controllers.md#no-such-heading", problems)
    check_target("docs/README.md", "#no-such-heading", problems)
    assert len(problems) == 3
    check_target("docs/README.md", "controllers.md#saturated-pd", problems)
    check_target("README.md", "docs/conventions.md#plus-layout", problems)
    assert len(problems) == 3
    assert slug("Leader-follower formation") == "leader-follower-formation"
    assert slug("Forces, torques and their signs") == "forces-torques-and-their-signs"
    assert slug("Whole vehicle (12 states)") == "whole-vehicle-12-states"
    line = "see " + _SPEC + " §4 and " + "is" + "sue 3 and ../" + "shared/x"
    hits = [w for w, rx in FORBIDDEN.items() if rx.search(line)]
    assert len(hits) == 4  # the section, the name, the issue and the path
