"""The README and the docs/ pages: every Markdown link and image outside code resolves to
a file of the repository, and every #anchor to a heading of its page (GitHub's anchors:
lowercase, punctuation dropped, spaces to hyphens, -1, -2 for repeats)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"(!?)\[((?:[^\[\]]|\[[^\]]*\])*)\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def _outside_code(text: str) -> list[str]:
    """The page's lines with fenced blocks and inline code blanked."""
    lines, fence = [], False
    for line in text.split("\n"):
        if line.lstrip().startswith("```"):
            fence = not fence
            lines.append("")
        else:
            lines.append("" if fence else re.sub(r"`[^`]*`", "``", line))
    return lines


def _anchors(page: Path) -> set[str]:
    seen, anchors = {}, set()
    for line in _outside_code(page.read_text()):
        match = re.match(r"^(#{1,6})\s+(.*?)\s*#*\s*$", line)
        if match:
            text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", match.group(2)).strip().lower()
            base = re.sub(r"[^\w\- ]", "", text).replace(" ", "-")
            count = seen.get(base, 0)
            seen[base] = count + 1
            anchors.add(base if count == 0 else f"{base}-{count}")
    return anchors


def test_every_link_and_image_of_the_pages_resolves():
    assert len(PAGES) > 5  # the README and its docs/ pages
    problems, checked = [], 0
    for page in PAGES:
        for number, line in enumerate(_outside_code(page.read_text()), 1):
            for bang, _, target in LINK.findall(line):
                checked += 1
                if re.match(r"^(https?|mailto):", target):
                    continue
                path, _, anchor = target.partition("#")
                destination = (page.parent / path).resolve() if path else page
                where = f"{page.relative_to(ROOT)}:{number}: {target}"
                if not destination.exists() or (bang and not destination.is_file()):
                    problems.append(f"{where}: no such file")
                elif anchor and anchor not in _anchors(destination):
                    problems.append(f"{where}: no such heading")
    assert checked > 50 and problems == [], problems
