"""No function of the dashboard's own JavaScript runs over 80 lines.

A view builds its DOM once from small functions (rendering, state and requests apart), so a
long function is one that mixes them. The check reads each module as text: strings, template
literals, comments and regular expressions are blanked, then every function (a declaration, a
method, an arrow function with a body) is measured from its header to its closing brace.
"""

import re
from pathlib import Path

FRONTEND = Path(__file__).resolve().parent.parent / "frontend_static"
MAX_LINES = 80

HEADER = re.compile(
    r"function\b\s*\*?\s*(?P<declared>[\w$]*)\s*\([^)]*\)\s*\{"
    r"|(?:(?P<assigned>[\w$]+)\s*[:=]\s*)?(?:async\s*)?(?:\([^()]*\)|[\w$]+)\s*=>\s*\{"
    r"|^\s*(?:async\s+)?(?P<method>[\w$]+)\s*\([^)]*\)\s*\{",
    re.M,
)
REGEX_BEFORE = re.compile(r"[(,=:\[!&|?{};+\-*%<>~^]\s*$")
"""A slash after one of these opens a regular expression, not a division."""
KEYWORDS = {"if", "for", "while", "switch", "catch", "function"}


def blank(text: str) -> str:
    """Blank `text` (newlines kept) so that only code's own braces remain."""
    return re.sub(r"[^\n]", " ", text)


def code_only(source: str) -> str:
    """`source` with comments, strings, regular expressions and the text of template literals
    blanked; a template's ``${…}`` stays code, templates nested in it included."""
    out: list[str] = []
    i, n = 0, len(source)
    templates: list[int] = []  # for each open ${ inside a template: the brace depth it opened at
    depth = 0

    def template_text(start: int) -> int:
        """Blank a template's text from `start` to its end or its next ${; where it stopped."""
        j = start
        while j < n and source[j] != "`" and not source.startswith("${", j):
            j += 2 if source[j] == "\\" else 1
        out.append(blank(source[start:j]))
        if j < n and source[j] == "`":
            out.append("`")
            return j + 1
        out.append("  ")  # the ${ opens code, not a block
        templates.append(depth)
        return j + 2

    while i < n:
        c = source[i]
        if source.startswith("//", i):
            j = source.find("\n", i)
            j = n if j < 0 else j
            out.append(blank(source[i:j]))
            i = j
        elif source.startswith("/*", i):
            j = source.index("*/", i) + 2
            out.append(blank(source[i:j]))
            i = j
        elif c == "/" and REGEX_BEFORE.search(source[max(0, i - 20) : i]):
            j = i + 1
            while j < n and source[j] != "/":
                j += 2 if source[j] == "\\" else 1
            out.append("/" + blank(source[i + 1 : j]) + "/")
            i = j + 1
        elif c in "'\"":
            j = i + 1
            while j < n and source[j] != c:
                j += 2 if source[j] == "\\" else 1
            out.append(c + blank(source[i + 1 : j]) + c)
            i = j + 1
        elif c == "`":
            out.append("`")
            i = template_text(i + 1)
        elif c == "}" and templates and templates[-1] == depth:
            templates.pop()
            out.append(" ")  # the ${'s closing brace, not code's
            i = template_text(i + 1)
        else:
            depth += (c == "{") - (c == "}")
            out.append(c)
            i += 1
    return "".join(out)


def functions(source: str) -> list[tuple[str, int, int]]:
    """(name, first line, lines) of every function with a body in `source`."""
    code = code_only(source)
    found = []
    for match in HEADER.finditer(code):
        name = match.group("declared") or match.group("assigned") or match.group("method")
        if match.group("method") in KEYWORDS:
            continue
        depth, end = 0, match.end() - 1
        for end in range(match.end() - 1, len(code)):
            depth += (code[end] == "{") - (code[end] == "}")
            if depth == 0:
                break
        header = match.group(0)
        first = code.count("\n", 0, match.start() + len(header) - len(header.lstrip())) + 1
        last = code.count("\n", 0, end) + 1
        found.append((name or "(anonymous)", first, last - first + 1))
    return found


def test_no_dashboard_function_runs_over_80_lines():
    modules = [p for p in FRONTEND.rglob("*.js") if "vendor" not in p.parts]
    assert len(modules) > 20
    long = [
        f"{path.relative_to(FRONTEND)}:{line} {name} ({length} lines)"
        for path in modules
        for name, line, length in functions(path.read_text())
        if length > MAX_LINES
    ]
    assert long == []


def test_the_check_measures_each_kind_of_function():
    source = (
        "export function declared(a, { b } = {}) {\n"
        + "  x();\n" * 3
        + "}\n"
        + "const arrow = async (event) => {\n"
        + '  const s = `${a ? `}` : "{"}` + "}" + /[}]/.source; // }\n'
        + "};\n"
        + "const object = {\n"
        + "  method(value) {\n"
        + "    if (value) {\n"
        + "      return 1;\n"
        + "    }\n"
        + "  },\n"
        + "};\n"
    )
    assert functions(source) == [("declared", 1, 5), ("arrow", 6, 3), ("method", 10, 5)]
