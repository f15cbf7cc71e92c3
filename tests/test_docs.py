"""Every relative link in README.md, CHANGELOG.md and docs/ points to a file that exists, and
every in-page anchor of the README to one of its headings (the docs build checks its own
cross-references with Sphinx's -W -n; CI has no network, so external links are not fetched)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def markdown_files() -> list[Path]:
    files = [ROOT / "README.md", ROOT / "CHANGELOG.md", ROOT / "benchmarks" / "RESULTS.md"]
    files += sorted(p for p in (ROOT / "docs").rglob("*.md") if "_build" not in p.parts
                    and "generated" not in p.parts)
    return [f for f in files if f.exists()]


def github_anchor(heading: str) -> str:
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def links(path: Path) -> list[str]:
    text = re.sub(r"^```.*?^```", "", path.read_text(), flags=re.S | re.M)  # not in code blocks
    return LINK.findall(text)


def test_the_link_pattern_finds_links_and_skips_code(tmp_path):
    sample = tmp_path / "sample.md"
    sample.write_text('[a](x.md) ![b](img.png "t")\n```\n[c](in_code.md)\n```\n')
    assert links(sample) == ["x.md", "img.png"]


def test_relative_links_point_to_existing_files():
    broken = []
    for path in markdown_files():
        for target in links(path):
            if re.match(r"^[a-z]+:", target) or target.startswith("#"):
                continue  # external (not fetched: no network in CI), or an anchor checked below
            file = target.split("#")[0]
            if not (path.parent / file).exists():
                broken.append(f"{path.relative_to(ROOT)}: {target}")
    assert not broken, "broken relative links:\n" + "\n".join(broken)


def test_readme_anchors_name_its_headings():
    readme = ROOT / "README.md"
    headings = {github_anchor(h) for h in re.findall(r"^#+ (.*)$", readme.read_text(), flags=re.M)}
    missing = [t for t in links(readme) if t.startswith("#") and t[1:] not in headings]
    assert not missing, f"README anchors without a heading: {missing}"


def test_every_docs_page_is_in_a_toctree():
    index = (ROOT / "docs" / "index.md").read_text()
    pages = [p.relative_to(ROOT / "docs").with_suffix("").as_posix()
             for p in (ROOT / "docs").rglob("*") if p.suffix in (".md", ".rst")
             and "_build" not in p.parts and "generated" not in p.parts and p.name != "index.md"]
    missing = [page for page in pages if page not in index]
    assert not missing, f"docs pages in no toctree of docs/index.md: {missing}"
