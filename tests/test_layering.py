"""Layering: only ``hybridgen.sim`` touches robosuite; everything else goes through the Simulator seam.

Scans the package source with ``ast``: outside ``hybridgen/sim/`` no module may import
robosuite (in any form, at any depth, by ``importlib`` string included) or read an
attribute named ``sim`` or ``env`` (robosuite's env and MjSim as SimEnv holds them). A
local variable or parameter called ``env`` is fine; ``x.env`` / ``x.sim`` is not.
"""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

import hybridgen

PACKAGE = Path(hybridgen.__file__).parent
FORBIDDEN_ATTRS = frozenset({"sim", "env"})
IMPORT_CALLS = frozenset({"import_module", "__import__", "find_spec"})
ATTR_CALLS = frozenset({"getattr", "hasattr", "setattr", "delattr"})

# (module path inside the package, the flagged expression) -> why it is legitimate
ALLOWED: dict[tuple[str, str], str] = {
    ("generation/attempt.py", "self.env"): "_Tracker's own field holding the Simulator it executes on, not robosuite's env",
    ("training/evaluate.py", "self.env"): "ObservationFeed's own field holding the Simulator it observes, not robosuite's env",
}


def _is_robosuite(name: str | None) -> bool:
    return bool(name) and (name == "robosuite" or name.startswith("robosuite."))


def _call_name(func: ast.expr) -> str | None:
    if isinstance(func, ast.Name):
        return func.id
    if isinstance(func, ast.Attribute):
        return func.attr
    return None


def _str_arg(call: ast.Call, i: int) -> str | None:
    if len(call.args) > i and isinstance(call.args[i], ast.Constant) and isinstance(call.args[i].value, str):
        return call.args[i].value
    return None


def violations(source: str) -> list[tuple[int, str]]:
    """(line, expression) of every robosuite import and ``.sim`` / ``.env`` access in ``source``."""
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, f"import {a.name}") for a in node.names if _is_robosuite(a.name)]
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0 and _is_robosuite(node.module):
                found.append((node.lineno, f"from {node.module} import ..."))
        elif isinstance(node, ast.Call):
            name = _call_name(node.func)
            if name in IMPORT_CALLS and _is_robosuite(_str_arg(node, 0)):
                found.append((node.lineno, ast.unparse(node)))
            elif name in ATTR_CALLS and _str_arg(node, 1) in FORBIDDEN_ATTRS:
                found.append((node.lineno, f"{ast.unparse(node.args[0])}.{_str_arg(node, 1)}"))
        elif isinstance(node, ast.Attribute) and node.attr in FORBIDDEN_ATTRS:
            found.append((node.lineno, ast.unparse(node)))
    return found


def _modules() -> list[tuple[str, Path]]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel.split("/")[0] != "sim":
            out.append((rel, path))
    return out


def test_nothing_outside_sim_imports_robosuite_or_reaches_into_it():
    bad, used = [], set()
    for rel, path in _modules():
        for line, expr in violations(path.read_text()):
            if (rel, expr) in ALLOWED:
                used.add((rel, expr))
            else:
                bad.append(f"{rel}:{line}: {expr}")
    assert not bad, "outside hybridgen/sim: use the Simulator seam instead of\n" + "\n".join(bad)
    stale = set(ALLOWED) - used
    assert not stale, f"allow-list entries no longer needed: {sorted(stale)}"


@pytest.mark.parametrize("snippet", [
    "import robosuite",
    "import robosuite.utils.transform_utils as T",
    "from robosuite.controllers import load_composite_controller_config",
    "def f():\n    from robosuite.models import arenas\n",
    "import importlib\nmod = importlib.import_module('robosuite.environments')",
    "from importlib import import_module\nimport_module('robosuite')",
    "rs = __import__('robosuite')",
    "def f(env):\n    return env.sim.data.qpos",
    "def f(env):\n    return env.env.table_offset",
    "class A:\n    def f(self):\n        return self.env",
    "x = make().sim",
    "def f(e):\n    return getattr(e, 'env')",
])
def test_the_scan_catches_each_kind_of_violation(snippet):
    assert violations(snippet), snippet


def test_the_scan_lets_plain_uses_of_the_name_env_pass():
    clean = '''
"""Docstrings may mention robosuite and env.sim freely."""
from ..sim import make_env
from ..sim.interface import Simulator
from . import env as env_module

def run(env: Simulator, sim=None, **kw):
    env = make_env("square_d0") if env is None else env
    env.step(env.target_to_action(env.eef_pose(), -1.0))
    out = dict(env=env, sim=sim)
    return getattr(env, "task", None), kw.get("env"), out["env"], "robosuite"
'''
    assert violations(clean) == []


def test_simenv_implements_the_simulator_protocol():
    from hybridgen.sim import SimEnv, Simulator

    members = [n for n, v in vars(Simulator).items() if not n.startswith("_") and (callable(v) or isinstance(v, property))]
    assert len(members) >= 10
    for name in members:
        proto, impl = vars(Simulator)[name], getattr(SimEnv, name, None)
        assert impl is not None, f"SimEnv lacks {name}"
        doc = (proto.fget if isinstance(proto, property) else proto).__doc__
        assert doc and len(doc.strip().splitlines()) == 1, f"Simulator.{name}: one line saying why it is there"
        if isinstance(proto, property):
            assert isinstance(impl, property), name
        else:
            assert list(inspect.signature(impl).parameters) == list(inspect.signature(proto).parameters), name
    init = ast.parse(inspect.getsource(SimEnv))
    assigned = {t.attr for n in ast.walk(init) if isinstance(n, ast.Assign) for t in n.targets
                if isinstance(t, ast.Attribute) and isinstance(t.value, ast.Name) and t.value.id == "self"}
    for name in Simulator.__annotations__:
        assert name in assigned, f"SimEnv never sets {name}"
