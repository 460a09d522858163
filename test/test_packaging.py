"""Packaging holds together: every import is declared, one version, one Python, links resolve.

The declared dependencies are read from setup.py itself (its ``setup()`` call captured, not
parsed by hand) and from package.xml; the imports from the source (``ast``); which
distribution provides a module from the venv's installed metadata.
"""

from __future__ import annotations

import ast
import importlib.metadata
import json
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from crawler_ros.interfaces import PACKAGES

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "crawler_ros"

#: Python dependencies as rosdep keys in package.xml (those that have one).
ROSDEP_KEYS = {"numpy": "python3-numpy", "yaml": "python3-yaml",
               "matplotlib": "python3-matplotlib"}


def setup_kwargs() -> dict[str, object]:
    """The keyword arguments setup.py passes to ``setup()``."""
    code = ("import json, setuptools, sys\n"
            "def capture(**kw):\n"
            "    kw.pop('ext_modules', None); kw.pop('long_description', None)\n"
            "    print(json.dumps(kw, default=str))\n"
            "setuptools.setup = capture\n"
            "exec(compile(open('setup.py').read(), 'setup.py', 'exec'),\n"
            "     {'__file__': 'setup.py', '__name__': '__main__'})\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=60, check=True)
    return json.loads(out.stdout)


def requirement_name(req: str) -> str:
    """``ros-jazzy-rclpy[fastrtps]>=1`` -> ``ros-jazzy-rclpy`` (normalised)."""
    name = re.match(r"[A-Za-z0-9._-]+", req).group(0)  # type: ignore[union-attr]
    return re.sub(r"[-_.]+", "-", name).lower()


def imported_modules() -> dict[str, set[str]]:
    """Top-level module -> the source files that import it (absolute imports only)."""
    found: dict[str, set[str]] = {}
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                found.setdefault(name.split(".")[0], set()).add(
                    str(path.relative_to(ROOT)))
    return found


def package_xml() -> ET.Element:
    return ET.parse(ROOT / "package.xml").getroot()


#: Interface packages crawler-ros build-interfaces makes (PyPI has none of them).
BUILT_INTERFACES = frozenset(PACKAGES)


def test_every_import_is_a_declared_dependency() -> None:
    kw = setup_kwargs()
    runtime = {requirement_name(r) for r in kw["install_requires"]}  # type: ignore[union-attr]
    extras = {x: {requirement_name(r) for r in reqs}
              for x, reqs in kw["extras_require"].items()}  # type: ignore[union-attr]
    optional = set().union(*(v for x, v in extras.items() if x != "test"))
    xml_deps = {e.text for e in package_xml() if e.tag.endswith("depend")}
    dists = importlib.metadata.packages_distributions()
    problems = []
    for module, files in sorted(imported_modules().items()):
        if module in sys.stdlib_module_names or module in ("crawler_ros", "__future__"):
            continue
        names = {re.sub(r"[-_.]+", "-", d).lower() for d in dists.get(module, [])}
        where = ", ".join(sorted(files))
        if module in BUILT_INTERFACES:  # PyPI has none: build-interfaces, or a ROS install
            if module not in xml_deps:
                problems.append(f"{module} (in {where}): no <exec_depend> in package.xml")
            continue
        if not names:
            problems.append(f"{module} (in {where}) is not installed in the test venv")
        elif any(n.startswith("ros-") for n in names):  # a ROS 2 package
            if f"ros-jazzy-{module.replace('_', '-')}" not in extras["ros"]:
                problems.append(f"{module} (in {where}): ros-jazzy-{module.replace('_', '-')} "
                                "missing from the ros extra")
            if module not in xml_deps:
                problems.append(f"{module} (in {where}): no <exec_depend> in package.xml")
        elif not names & (runtime | optional):
            problems.append(f"{module} (in {where}): {sorted(names)} not in install_requires "
                            "or an extra")
        elif module in ROSDEP_KEYS and ROSDEP_KEYS[module] not in xml_deps:
            problems.append(f"{module}: {ROSDEP_KEYS[module]} missing from package.xml")
    assert not problems, "\n".join(problems)


def test_extras_and_entry_points() -> None:
    kw = setup_kwargs()
    extras = {x: {requirement_name(r) for r in reqs}
              for x, reqs in kw["extras_require"].items()}  # type: ignore[union-attr]
    assert {"ros", "plot", "sweep", "live", "test"} <= set(extras)
    assert {"dask", "distributed", "pyarrow"} <= extras["sweep"]
    assert extras["live"] == {"foxglove-sdk", "websockets"}  # websockets: the gate
    assert {"ros-jazzy-trajectory-msgs", "ros-jazzy-rcl-interfaces",
            "ros-jazzy-builtin-interfaces"} <= extras["ros"]
    # the test extra can run every test: the optional extras and the websocket client
    assert extras["plot"] | extras["sweep"] | extras["live"] | {"websockets"} <= extras["test"]
    assert "mcap-ros2-support" in {requirement_name(r) for r in kw["install_requires"]}
    scripts = dict(e.split(" = ") for e in kw["entry_points"]["console_scripts"])
    assert set(scripts) == {"crawler-ros", "crawler_sim", "crawler_gait", "crawler_recorder",
                            "crawler_replay", "crawler_foxglove"}
    for target in scripts.values():  # each names a function of a module of ours
        module, func = target.split(":")
        path = ROOT / Path(*module.split("."))
        source = path.with_suffix(".py").read_text()
        assert re.search(rf"^def {func}\(|^{func} = ", source, re.M), target
    assert "tests_require" not in kw


def test_one_version_one_python_one_license() -> None:
    kw = setup_kwargs()
    init = (PACKAGE / "__init__.py").read_text()
    assert re.search(r'__version__ = "([^"]+)"', init).group(1) == kw["version"]  # type: ignore
    assert package_xml().findtext("version") == kw["version"]
    assert kw["python_requires"] == ">=3.11"
    assert 'target-version = "py311"' in (ROOT / "pyproject.toml").read_text()
    assert "sys.version_info >= (3, 11)" in (ROOT / "Makefile").read_text()
    assert "Python >= 3.11" in (ROOT / "README.md").read_text()
    license_text = (ROOT / "LICENSE").read_text()
    assert "Apache License" in license_text and "Version 2.0, January 2004" in license_text
    assert "END OF TERMS AND CONDITIONS" in license_text
    assert kw["license"] == package_xml().findtext("license") == "Apache-2.0"
    maintainer = package_xml().find("maintainer")
    assert maintainer is not None and maintainer.text == "crawler_ros maintainers"
    assert not re.search(r"@example\.(org|com)$", maintainer.get("email", ""))
    assert kw["maintainer_email"] == maintainer.get("email")


def test_citation_file_names_this_version_and_the_paper() -> None:
    import yaml

    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["message"] and cff["title"]
    assert cff["version"] == setup_kwargs()["version"]
    assert cff["license"] == setup_kwargs()["license"]
    assert cff["authors"] and all("name" in a or "family-names" in a for a in cff["authors"])
    paper = cff["references"][0]
    assert (paper["journal"], paper["year"], paper["doi"]) == (
        "Meccanica", 2017, "10.1007/s11012-016-0408-0")
    for doc in ("README.md", "docs/model.md"):  # where readers look first
        assert paper["doi"] in (ROOT / doc).read_text()


def test_share_holds_config_and_launch() -> None:
    kw = setup_kwargs()
    data = {dest: set(files) for dest, files in kw["data_files"]}  # type: ignore[misc]
    folders = [ROOT / "launch", ROOT / "config", *(p for p in (ROOT / "config").rglob("*")
                                                   if p.is_dir())]
    for folder in folders:  # every file of launch/ and config/ lands in share/, as it is
        on_disk = {str(p.relative_to(ROOT)) for p in folder.iterdir() if p.is_file()}
        dest = f"share/crawler_ros/{folder.relative_to(ROOT)}"
        assert on_disk and data.get(dest) == on_disk, dest
    assert data["share/ament_index/resource_index/packages"] == {"resource/crawler_ros"}
    assert "package.xml" in data["share/crawler_ros"]


LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")


@pytest.mark.parametrize("doc", sorted([ROOT / "README.md", *ROOT.glob("docs/*.md")]),
                         ids=lambda p: p.name)
def test_every_link_resolves_inside_the_repository(doc: Path) -> None:
    text = doc.read_text()
    assert "../shared" not in text and "/work/" not in text
    for m in LINK.finditer(text):
        target = (m.group(1) or m.group(2)).split("#")[0]
        if not target or re.match(r"[a-z]+:", target):
            continue  # an anchor, or a web address
        resolved = (doc.parent / target).resolve()
        assert resolved.is_relative_to(ROOT) and resolved.exists(), f"{doc.name}: {target}"


def test_ci_runs_make_test_and_fails_when_no_test_ran(tmp_path: Path) -> None:
    """``.ci/run`` is ``make test`` under ``set -e``: any failing step, pytest's exit 5 ("no
    tests ran") included, fails CI. Checked with a stand-in ``make`` that exits like pytest."""
    ci = ROOT / ".ci" / "run"
    assert ci.stat().st_mode & 0o111, ".ci/run is not executable"
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "make").write_text("#!/bin/sh\necho \"make $*\" >> \"$CALLS\"\nexit $CODE\n")
    (fake / "make").chmod(0o755)
    for code, want in ((0, 0), (5, 5), (1, 1)):
        calls = tmp_path / f"calls{code}"
        res = subprocess.run([str(ci)], capture_output=True, text=True, timeout=30,
                             env={"PATH": f"{fake}:/usr/bin:/bin", "CALLS": str(calls),
                                  "CODE": str(code)})
        assert res.returncode == want, (code, res.stdout + res.stderr)
        assert calls.read_text() == "make test\n"
    # exit 5 reaches make: pytest is the recipe's last command, not piped or `|| true`
    assert re.search(r"^\t\$\(ROS_ENV\) \$\(PY\) -m pytest -q [^|;&]* test$",
                     (ROOT / "Makefile").read_text(), re.M)
