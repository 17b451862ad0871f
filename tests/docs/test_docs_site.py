"""The documentation builds with warnings as errors, and its spec reference lists every key that
`granulab keys` lists (it is generated from the same models)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

from granulab.config import CampaignSpec, PreparationSpec, RunSpec, spec_reference

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                           str(REPO / "docs"), str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-5000:]
    return out


def test_the_docs_build_without_warnings(site):
    assert (site / "index.html").is_file()
    pages = {p.stem for p in (REPO / "docs").glob("*.md")}
    built = {p.stem for p in site.glob("*.html")}
    assert pages <= built, pages - built  # every page is in the site (and in a table of contents: -W)


def test_the_spec_reference_lists_every_key(site):
    text = re.sub(r"<[^>]+>", " ", (site / "reference" / "spec.html").read_text())
    for model in (RunSpec, PreparationSpec, CampaignSpec):
        for row in spec_reference(model):
            name = row.key.rsplit(".", 1)[-1]
            assert name in text, row.key
            if row.type == "table":
                assert f"[{row.key}]" in text, row.key
    # a table of the run spec, with its keys' types and defaults
    assert "[test.membrane]" in text and "confining_stress" in text and "one of" in text


def test_the_history_columns_are_listed(site):
    from granulab.lab.compression import HISTORY_COLUMNS

    text = (site / "measurements.html").read_text()
    for name, _, _ in HISTORY_COLUMNS:
        assert name in text, name


def test_no_page_is_left_unfinished():
    """No placeholder, no to-do: a page a reader meets is finished."""
    for page in [REPO / "README.md", *(REPO / "docs").rglob("*.md")]:
        text = page.read_text()
        for mark in ("PLACEHOLDER", "TODO", "FIXME", "XXX"):
            assert mark not in text, (page.name, mark)
