"""The Python API as a user meets it: docs/python.md matches the code, and every example
(the page's tour, the README's "From Python", examples/tour.ipynb) runs as written."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from crawler_ros import apidoc

ROOT = Path(__file__).resolve().parents[1]


def python_blocks(markdown: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", markdown, flags=re.S)


def run_python(code: str, tmp_path: Path) -> subprocess.CompletedProcess[str]:
    """``code`` in a fresh interpreter, as a user would run it (no display: Agg)."""
    script = tmp_path / "example.py"
    script.write_text(code)
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=300)


def test_the_reference_page_is_generated_from_the_code() -> None:
    page = (ROOT / "docs" / "python.md").read_text()
    assert page == apidoc.markdown(), ("docs/python.md is stale: run "
                                       "`python -m crawler_ros.apidoc > docs/python.md`")
    for module, _purpose in apidoc.MODULES:  # every exported name is on the page
        names = getattr(__import__(module, fromlist=["x"]), "__all__", [])
        for name in names:
            assert f"`{name}" in page, (module, name)


@pytest.mark.parametrize("doc", ["docs/python.md", "README.md"])
def test_python_examples_in_the_docs_run(doc: str, tmp_path: Path) -> None:
    blocks = python_blocks((ROOT / doc).read_text())
    assert blocks, f"{doc} has no python example"
    for block in blocks:
        out = run_python(block, tmp_path)
        assert out.returncode == 0, f"{doc}:\n{block}\n{out.stderr}"


def test_the_example_notebook_runs(tmp_path: Path) -> None:
    nb = json.loads((ROOT / "examples" / "tour.ipynb").read_text())
    assert nb["nbformat"] == 4 and nb["cells"]
    assert all(c["cell_type"] in ("markdown", "code") and "source" in c for c in nb["cells"])
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert all(c["outputs"] == [] for c in code), "commit the notebook without outputs"
    # the cells in order, in one interpreter, as Jupyter's "Run all" does
    program = "\n\n".join("".join(c["source"]) for c in code)
    program += ("\nassert abs(cols['displacement_per_period'][-1] - "
                "closed_forms.displacement('backward', amplitudes[-1])) < 1e-12\n")
    out = run_python(program, tmp_path)
    assert out.returncode == 0, out.stderr
    compared = re.findall(r"(\w+) +([-+][0-9.]+) per period \(closed form ([-+][0-9.]+)\)",
                          out.stdout)
    assert [g for g, _a, _b in compared] == ["backward", "forward", "both_ways"]
    assert all(a == b for _g, a, b in compared), compared
