"""No function in the package is longer than about 80 lines unless a comment at its def says why.

A function's length here is its lines from ``def`` to its last line, less its
docstring (numpydoc docstrings with units are asked for and can be long; they
do not make the code harder to follow). Nested functions count in their
parent's length and are checked themselves. A function may be longer when a
comment ``# long: <why>`` stands on its ``def`` line (or any line of its
signature) or on the line just above its decorators and ``def``.

Run as a script to list the offenders::

    python tests/test_function_length.py
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "pipeline"
#: Lines of code (docstring excluded) above which a function must say why it is long.
MAX_LINES = 80
#: While False, offenders make the test xfail with their list (shown by ``-ra``) instead of failing:
#: the check was written before the package passed it (issue 18); enforced since it does (15:13, session 3).
ENFORCED = True
_WHY = re.compile(r"#\s*long:\s*\S")


def _code_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    n = node.end_lineno - node.lineno + 1
    first = node.body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
        n -= first.end_lineno - first.lineno + 1
    return n


def _says_why(node: ast.FunctionDef | ast.AsyncFunctionDef, lines: list[str]) -> bool:
    top = min([node.lineno, *(d.lineno for d in node.decorator_list)])
    signature_end = node.body[0].lineno - 1  # the line before the body holds the signature's end
    candidates = lines[top - 2 : top - 1] if top >= 2 else []
    candidates += lines[node.lineno - 1 : max(signature_end, node.lineno)]
    return any(_WHY.search(line) for line in candidates)


def long_functions(source: str, name: str = "<source>", max_lines: int = MAX_LINES) -> list[tuple[str, int, str, int]]:
    """``(file, line, function, code lines)`` of every function longer than ``max_lines`` that does not say why."""
    lines = source.splitlines()
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            n = _code_lines(node)
            if n > max_lines and not _says_why(node, lines):
                out.append((name, node.lineno, node.name, n))
    return sorted(out)


def package_offenders() -> list[tuple[str, int, str, int]]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        out += long_functions(path.read_text(), str(path.relative_to(PACKAGE.parent)))
    return out


def _listing(offenders) -> str:
    return "\n".join(f"{f}:{line} {name} ({n} lines)" for f, line, name, n in offenders)


def _function(body_lines: int, *, docstring_lines: int = 0, def_comment: str = "", above: str = "") -> str:
    doc = ['    """' + "doc", *["    text"] * max(docstring_lines - 2, 0), '    """'] if docstring_lines else []
    return (
        "\n".join([*([above] if above else []), f"def f(x):{def_comment}", *doc, *["    x = x + 1"] * (body_lines - 1)])
        + "\n"
    )


def test_a_long_function_is_found_and_its_docstring_is_not_counted():
    assert long_functions(_function(80)) == []  # def line + 79 body lines: exactly at the limit
    assert long_functions(_function(81)) == [("<source>", 1, "f", 81)]
    assert long_functions(_function(80, docstring_lines=40)) == []


def test_a_comment_at_the_def_saying_why_lets_a_function_be_long():
    assert long_functions(_function(120, def_comment="  # long: one table of constants")) == []
    assert long_functions(_function(120, above="# long: the paper's algorithm 2, step by step")) == []
    # the word alone says nothing
    assert len(long_functions(_function(120, def_comment="  # long:"))) == 1
    # a long nested function is found beside its parent
    nested = "def outer():\n" + "".join("    " + line + "\n" for line in _function(90).splitlines())
    assert [name for _, _, name, _ in long_functions(nested)] == ["outer", "f"]


def test_no_function_in_the_package_is_longer_than_80_lines_unless_its_def_says_why():
    offenders = package_offenders()
    if offenders and not ENFORCED:
        pytest.xfail(f"not enforced yet; {len(offenders)} long functions:\n{_listing(offenders)}")
    assert not offenders, f"functions over {MAX_LINES} lines without '# long: <why>' at the def:\n{_listing(offenders)}"


if __name__ == "__main__":
    found = package_offenders()
    print(_listing(found) or "none")
    sys.exit(1 if found else 0)
