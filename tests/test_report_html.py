"""report.html: written beside an evaluation's CSVs, self-contained, and working in a real browser."""

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from experiments.evaluation.evaluate import main as evaluate_main
from experiments.evaluation.html_report import MAX_POINTS, report_data, write_report
from experiments.evaluation.runner import evaluate

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def episodes():
    return evaluate(ROOT / "configs/scenarios/ci.yaml", "mpc", "daqp", progress=False)


def test_the_page_data_holds_every_mission_and_agent_with_thinned_paths(episodes):
    d = report_data({"A": episodes, "B": episodes[:1]})
    assert d["agents"] == ["A", "B"] and len(d["missions"]) == len(episodes)
    m = d["missions"][0]
    assert set(m["agents"]) == {"A", "B"}
    path = m["agents"]["A"]["path"]
    assert 2 <= len(path) <= MAX_POINTS and path[0] == np.round(episodes[0].path[0], 2).tolist()
    assert all(len(o["i"]) >= 12 for o in m["obstacles"])  # a box: 6 faces, 2 triangles each
    assert "marked" not in m["agents"]["A"]  # an agent that marks no step draws no marks
    import dataclasses

    e = dataclasses.replace(episodes[0], marked=np.arange(len(episodes[0].path) - 1) == 3)
    marks = report_data({"F": [e]})["missions"][0]["agents"]["F"]["marked"]
    assert marks == np.round(episodes[0].path[[3]], 3).tolist()


def test_the_page_is_self_contained(episodes, tmp_path):
    page = write_report(tmp_path / "r.html", {"MPC": episodes}, "t <b>").read_text()
    assert "<title>t &lt;b&gt;</title>" in page
    assert not re.search(r"""<script[^>]+src=|<link[^>]+href=["']https?:""", page)  # nothing fetched
    data = page.split('<script id="data" type="application/json">')[1].split("</script>")[0]
    assert json.loads(data)["agents"] == ["MPC"]


def test_every_evaluation_writes_its_report(tmp_path):
    assert evaluate_main(["--scenarios", str(ROOT / "configs/scenarios/ci.yaml"), "--solver", "daqp",
                          "--out", str(tmp_path / "run"), "--no-figures", "--quiet"]) == 0
    assert (tmp_path / "run" / "report.html").stat().st_size > 100_000


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (.ci/run installs it)")
def test_the_report_loads_without_errors_and_draws_the_3d_view_in_chromium(episodes, tmp_path):
    sync_playwright = pytest.importorskip("playwright.sync_api").sync_playwright
    import dataclasses

    # the copy's steps marked as a safety filter's changed actions: drawn as their own trace
    marked = [dataclasses.replace(e, marked=np.arange(len(e.path) - 1) % 7 == 0) for e in episodes]
    page_file = write_report(tmp_path / "r.html", {"MPC": episodes, "copy": marked}, "browser test")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM,
                                    args=["--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader"])
        page = browser.new_page()
        errors: list[str] = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(page_file.as_uri())
        page.wait_for_function("window.viewDrawn !== undefined", timeout=60_000)
        assert page.evaluate("document.querySelectorAll('#view canvas').length") >= 1  # plotly's WebGL scene
        assert page.evaluate("document.querySelectorAll('#missions tr[data-key]').length") == len(episodes)
        assert page.evaluate("document.getElementById('view').data.some(t => t.name.includes('filter intervened'))")
        page.click("#missions th[data-k='mission']")  # sorting redraws the table
        assert page.inner_text("#missions th[data-k='mission']").endswith("\u25b2")
        page.select_option("#filter", "differ")  # the two agents agree: no mission differs
        assert page.evaluate("document.querySelectorAll('#missions tr[data-key]').length") == 0
        browser.close()
    assert errors == []
