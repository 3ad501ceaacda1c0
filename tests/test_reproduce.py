"""``boomerang reproduce`` (`boomerang_jax.reproduce`): the scripts run, the index links
every figure it shows, carries every paper-vs-ours record, and reports a failed script."""

import json
import os
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest

from boomerang_jax import reproduce
from boomerang_jax.cli import main
from boomerang_jax.validation import DesignError

ROOT = Path(__file__).resolve().parent.parent


class _Page(HTMLParser):
    """The local files an HTML page links (img src, a href) and its table rows' classes."""

    def __init__(self):
        super().__init__()
        self.links, self.rows = [], []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.links.append(attrs["src"])
        elif tag == "a" and not attrs["href"].startswith("#"):
            self.links.append(attrs["href"])
        elif tag == "tr" and "class" in attrs:
            self.rows.append(attrs["class"])


def _page(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text())
    return page


# A stand-in for a reproduction script: writes a figure and a JSON file holding two
# records (one agreeing, one not), or fails as told (one exits 1, one writes nothing).
FAKE = """
import json, sys
from pathlib import Path
out = Path(sys.argv[sys.argv.index("--out") + 1])
out.mkdir(parents=True)
if "{name}" == "trim_stability":
    sys.exit("trim_stability: broke on purpose")
if "{name}" == "cyclic_loads":
    sys.exit(0)  # ends well but leaves no numbers: a failure too
(out / "{name}.png").write_bytes(b"\\x89PNG fake")
records = {{"a": {{"paper": 1.0, "ours": 1.0, "unit": "m", "tolerance": 0.1, "agrees": True}},
            "b": [{{"paper": 2.0, "ours": 2.5, "unit": "", "tolerance": 0.1, "agrees": False,
                   "reason": "the paper rounds"}}]}}
(out / "{name}.json").write_text(json.dumps(records))
print("{name} done")
"""


@pytest.fixture
def fake_experiments(tmp_path):
    folder = tmp_path / "experiments"
    folder.mkdir()
    for name in reproduce.NAMES:
        (folder / f"{name}.py").write_text(FAKE.format(name=name))
    return folder


def test_the_index_shows_each_figure_beside_its_records_and_a_failure(
    fake_experiments, tmp_path, capsys
):
    out = tmp_path / "out"
    argv = ["reproduce", "--out", str(out), "--experiments", str(fake_experiments), "--quiet"]
    assert main([*argv, "--skip", "layover"]) == 1  # one script failed
    captured = capsys.readouterr()
    assert "failed: cyclic_loads, trim_stability" in captured.err
    summary = json.loads((out / "reproduce.json").read_text())
    results = {r["name"]: r for r in summary["reproductions"]}
    assert list(results) == [n for n in reproduce.NAMES if n != "layover"]
    assert results["trim_stability"]["returncode"] == 1
    assert results["cyclic_loads"]["returncode"] == 1
    assert "wrote no" in results["cyclic_loads"]["output"]
    assert "broke on purpose" in results["trim_stability"]["output"]
    ran = results["vn_contours"]
    assert ran["returncode"] == 0 and ran["figures"] == ["vn_contours.png"]
    assert [(r["quantity"], r["agrees"]) for r in ran["records"]] == [("a", True), ("b / 0", False)]
    page = _page(out / "index.html")
    assert page.links and all((out / link).is_file() for link in page.links), page.links
    assert sum(link.endswith(".png") for link in page.links) == 3  # the three that ran
    assert page.rows.count("agree") == 3 and page.rows.count("differ") == 3
    assert "the paper rounds" in (out / "index.html").read_text()


def test_names_and_folders_are_checked_before_anything_runs(tmp_path):
    with pytest.raises(DesignError, match="--only fig43: unknown; allowed: vn_contours"):
        reproduce.selected("fig43")
    with pytest.raises(DesignError, match="leave no reproduction"):
        reproduce.selected("layover", "layover")
    assert [r.name for r in reproduce.selected(skip="layover")] == list(reproduce.NAMES[:-1])
    with pytest.raises(DesignError, match="no experiments folder with the reproduction scripts"):
        reproduce.experiments_folder(tmp_path)
    assert reproduce.experiments_folder(ROOT / "experiments") == ROOT / "experiments"


@pytest.mark.slow
def test_figs_8_to_10_reproduce_into_a_page_whose_links_resolve(tmp_path):
    """The real script for Figs 8-10, run by the command in a fresh process: its
    figure is linked and its six records (the V_n = 0 circle's diameter and centre at
    three chi) agree with the paper."""
    out = tmp_path / "reproduce"
    env = {**os.environ, "BOOMERANG_JAX_CACHE": "off"}
    command = [sys.executable, "-m", "boomerang_jax.cli", "reproduce", "--only", "vn_contours",
               "--out", str(out), "--experiments", str(ROOT / "experiments")]  # fmt: skip
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert "6 of 6 paper numbers agree" in done.stdout
    page = _page(out / "index.html")
    assert "vn_contours/vn_contours.png" in page.links
    assert all((out / link).is_file() for link in page.links)
    assert page.rows == ["agree"] * 6
