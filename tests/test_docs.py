"""The manual: the documentation site builds with no broken link or API reference, and
README stays a user's manual (short, no dated measurement diary)."""

import os
import re
import subprocess
import sys
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
README_MAX_LINES = 250
# a dated run ("2026-12-21 at about 03:25", "2026-12-21, 06:10") or a diary's wording
DIARY = re.compile(r"Measured again|this morning|[0-9]{4}-[0-9]{2}-[0-9]{2}.{0,20}(at about|[0-9]{2}:[0-9]{2})")


def mkdocs_build(site: Path) -> subprocess.CompletedProcess:
    """`mkdocs build --strict` of the repository's site into `site`."""
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)


def test_docs_build_strict_with_every_page_and_api_reference(tmp_path):
    done = mkdocs_build(tmp_path / "site")
    assert done.returncode == 0, done.stdout + done.stderr
    for page in ["model", "optimizer", "captures", "guidance", "studies", "logs", "fmu", "benchmarks",
                 "scenarios", "api/solve"]:
        assert (tmp_path / "site" / page / "index.html").is_file(), page
    api = (tmp_path / "site" / "api" / "solve" / "index.html").read_text()
    assert "Plans the reel acceleration" in api  # towcable.planning.run.solve's docstring, rendered


def test_readme_is_a_short_manual_without_dated_runs():
    lines = README.read_text().splitlines()
    assert len(lines) < README_MAX_LINES, f"README.md has {len(lines)} lines"
    diary = [f"{k}: {line}" for k, line in enumerate(lines, start=1) if DIARY.search(line)]
    assert not diary, "dated measurements belong in docs/benchmarks.md:\n" + "\n".join(diary)


def test_readme_links_to_docs_pages_that_exist():
    targets = re.findall(r"\]\((docs/[^)#]+)", README.read_text())
    assert targets
    assert [t for t in targets if not (ROOT / t).is_file()] == []
