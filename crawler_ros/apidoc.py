"""``docs/python.md``: the public Python API, generated from the code itself.

Every name a module exports (its ``__all__``) with its signature and the first paragraph of
its docstring, module by module, after a short tour. ``python -m crawler_ros.apidoc >
docs/python.md`` writes it; a test keeps the page in sync with the code, so it cannot
describe a function that does not exist (or miss one that does). No ROS import: the modules
listed here are the ROS-free floors.
"""

from __future__ import annotations

import enum
import importlib
import inspect
import re

#: The documented modules, in reading order, with what each is for.
MODULES: tuple[tuple[str, str], ...] = (
    ("crawler_ros.model", "the exact solver: parameters, the stasis domain K, the crawler and "
                          "its evolution, schedules, gaits, periodic runs"),
    ("crawler_ros.model.closed_forms", "the paper's closed forms, as corrected in "
                                       "docs/model.md"),
    ("crawler_ros.analysis", "runs read back from bags, and their re-simulation"),
    ("crawler_ros.bag", "bags in the rosbag2 dialect of MCAP: read, write, repair"),
    ("crawler_ros.sweep", "parameter sweeps: SPECs, local or Dask execution, results"),
    ("crawler_ros.sim", "the simulator's engine without ROS (what crawler_sim runs)"),
    ("crawler_ros.control", "gait controllers without ROS: phase tables, the calibrated gait"),
    ("crawler_ros.documents", "the safe reader of YAML/JSON input documents"),
)

TOUR = '''\
A crawler is a `CrawlerParams` (k_i, L_i, F+, F-) and a `Crawler` holding the exact state;
schedules of constant-rate steps drive it, and nothing is ever time-stepped: every slip event
is located exactly (docs/model.md).

```python
from crawler_ros.model import (Crawler, CrawlerParams, closed_forms, gait_schedule,
                               gait_steps, run_periodic)

params = CrawlerParams(stiffness=[1, 1], rest_length=[1, 1],
                       friction_forward=1.0, friction_backward=1.5)
crawler = Crawler(params)
crawler.run(gait_schedule("backward", amplitude=8.0, phase_duration=1.0, periods=10))
print(crawler.legs, crawler.regime.code, crawler.energy.dissipated)

# one period's exact limit cycle: displacement, events, dissipation per period, contraction
orbit = run_periodic(params, gait_steps("backward", 8.0, 1.0), max_periods=50)
print(orbit.displacement_per_period, closed_forms.displacement("backward", 8.0))
```

`examples/tour.ipynb` goes further (the exact trajectory plotted, a batch of crawlers);
a test runs it. The rest of this page is every public name, generated from the code.
'''


def _first_paragraph(obj: object) -> str:
    doc = inspect.getdoc(obj) or ""
    paragraph = doc.split("\n\n")[0]
    return " ".join(paragraph.split())


def _annotation(text: object) -> str:
    text = text if isinstance(text, str) else inspect.formatannotation(text)
    return re.sub(r"ForwardRef\('([^']*)'\)", r"\1", text).strip("'")


def _signature(name: str, obj: object) -> str:
    if inspect.isclass(obj) and issubclass(obj, enum.Enum):
        return f"{name}: " + ", ".join(f"{m.name} = {m.value!r}" for m in obj)
    if not callable(obj):  # inspect.signature would refuse it (TypeError)
        return name
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return name
    parts = []
    for p in sig.parameters.values():
        text = p.name if p.kind is not p.VAR_POSITIONAL else f"*{p.name}"
        if p.kind is p.VAR_KEYWORD:
            text = f"**{p.name}"
        if p.annotation is not p.empty:
            text += f": {_annotation(p.annotation)}"
        if p.default is not p.empty:
            text += f" = {re.sub(r' at 0x[0-9a-f]+', '', repr(p.default))}"
        parts.append(text)
    returns = ""
    if sig.return_annotation is not sig.empty and not inspect.isclass(obj):
        returns = f" -> {_annotation(sig.return_annotation)}"
    return f"{name}({', '.join(parts)}){returns}"


def _kind(obj: object) -> str:
    if inspect.isclass(obj):
        return "class"
    if inspect.ismodule(obj):
        return "module"
    if callable(obj):
        return "function"
    return "constant"


def module_markdown(module_name: str, purpose: str) -> str:
    """One module's section: its exported names, signatures and summaries."""
    module = importlib.import_module(module_name)
    names = getattr(module, "__all__", None)
    if names is None:  # a module without __all__: its public functions and classes
        names = [n for n, v in vars(module).items() if not n.startswith("_")
                 and getattr(v, "__module__", None) == module_name
                 and (inspect.isclass(v) or inspect.isfunction(v))]
    lines = [f"## `{module_name}`", "", f"{purpose[0].upper()}{purpose[1:]}.", ""]
    for name in sorted(names, key=str.lower):
        obj = getattr(module, name)
        kind = _kind(obj)
        head = _signature(name, obj) if kind in ("class", "function") else name
        if kind == "class" and issubclass(obj, enum.Enum):
            kind = "enum"
        summary = _first_paragraph(obj) if kind != "constant" else ""
        lines.append(f"- {kind} `{head}`" + (f": {summary}" if summary else ""))
        if kind == "class":
            lines += _members(obj)
    return "\n".join(lines) + "\n"


def _members(cls: type) -> list[str]:
    """The public methods and properties a class defines itself, one line each."""
    out = []
    for name, value in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(value, property):
            out.append(f"  - property `{name}`: {_first_paragraph(value)}".rstrip(": "))
        elif isinstance(value, (classmethod, staticmethod)):
            out.append(f"  - `{_signature(name, value.__func__)}`: "
                       f"{_first_paragraph(value.__func__)}")
        elif inspect.isfunction(value):
            sig = _signature(name, value).replace("(self, ", "(").replace("(self)", "()")
            out.append(f"  - `{sig}`: {_first_paragraph(value)}")
    return out


def markdown() -> str:
    """The whole page."""
    head = ("# The Python API\n\nGenerated from the code by `python -m crawler_ros.apidoc > "
            "docs/python.md`; a test keeps it in sync. Everything here works without ROS.\n")
    return "\n".join([head, TOUR, *(module_markdown(m, p) for m, p in MODULES)])


if __name__ == "__main__":
    print(markdown(), end="")
