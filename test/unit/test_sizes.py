"""Small pieces: no function of the package is longer than 60 lines or takes more than 7 parameters.

Options travel in dataclasses (their generated constructors are not written out, so the walk never sees
them). The walk parses the source: nothing is imported.
"""
import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "robust_planner"
MAX_LINES, MAX_PARAMS = 60, 7


def _functions(text: str, name: str) -> list[tuple[str, int, int, int]]:
    """(name, line, lines, parameters) of every function in ``text`` (``self``/``cls`` not counted)."""
    out = []
    for node in ast.walk(ast.parse(text, name)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = node.args
            params = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs)
            if a.args and a.args[0].arg in ("self", "cls"):
                params -= 1
            out.append((node.name, node.lineno, node.end_lineno - node.lineno + 1, params))
    return out


def _offenders(text: str, name: str) -> list[str]:
    return [f"{name}:{line}: {fn}: {n} lines, {p} parameters" for fn, line, n, p in _functions(text, name)
            if n > MAX_LINES or p > MAX_PARAMS]


def test_no_function_is_too_long_or_takes_too_many_parameters():
    bad = [o for f in sorted(PKG.rglob("*.py")) for o in _offenders(f.read_text(), str(f.relative_to(PKG.parent)))]
    assert bad == [], "\n".join(bad)


@pytest.mark.parametrize("source, want", [
    ("def f(a, b, c, d, e, f, g, h):\n    pass\n", "f: 2 lines, 8 parameters"),
    ("class C:\n    def m(self, a, *, b, c, d, e, f, g, h):\n        pass\n", "m: 2 lines, 8 parameters"),
    ("def long():\n" + "    x = 1\n" * 60, "long: 61 lines, 0 parameters"),
])
def test_the_walk_finds_an_offender(source, want):
    assert any(want in o for o in _offenders(source, "probe.py"))


def test_seven_parameters_and_sixty_lines_pass():
    source = "def f(a, b, c, d, e, f, g):\n" + "    x = 1\n" * 59
    assert _offenders(source, "probe.py") == []
