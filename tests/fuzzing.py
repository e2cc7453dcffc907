"""Generated hairstyle and animation files for the fuzz test: valid files with a few of
their values, keys or bytes changed into what a stranger (or a slip) might write."""

import math
import tomllib

from click.testing import CliRunner
from hypothesis import strategies as st

from conftest import SMALL
from tsvpov.cli import main

#: Budgets lowered for the fuzz runs, so that no generated file takes long to build.
FUZZ_LIMITS = ("--limit", "samples=200000", "--limit", "comb=2e6", "--limit", "teeth=5e7")

BASE_STYLE = tomllib.loads(SMALL.replace("hairs = 300", "hairs = 12"))
BASE_ANIMATION = tomllib.loads("""
seed = 3
fps = 12
[[key]]
frame = 1
hairstyle = "a.toml"
[[key]]
frame = 4
hairstyle = "a.toml"
easing = "smooth"
[[pose]]
frame = 1
[[pose]]
frame = 4
rotate = [0.0, 30.0, 0.0]
translate = [0.0, 0.1, 0.0]
[pose.curves.sheet]
u2 = [[0.0, 0.0, 0.1], [0.0, 0.0, 0.2], [0.0, 0.0, 0.1]]
""")

_floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e308, -1e308, 5e-324, 1e150, 1e-9, 1e6, 0.5, -1.0, 2.0, 1e-12]),
    st.floats(-2.0, 2.0),
)
_ints = st.one_of(st.integers(-3, 40), st.sampled_from([0, 1, 2, 10**6, 10**7, 2**63 - 1, -(2**63)]),
                  st.integers(-(10**30), 10**30))
_strings = st.one_of(st.text(max_size=12), st.sampled_from(["", "default", "none", "../x.obj", "/etc/passwd",
                                                            "\x1b[2J", "a\nb", "h.obj", "a.toml", "x" * 300]))
_scalars = st.one_of(_floats, _ints, st.booleans(), _strings)
_values = st.recursive(_scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                         st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                       max_leaves=8)


def _paths(data, prefix=()):
    """Every place in a parsed file: key paths to tables, arrays and values."""
    yield prefix
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _paths(v, prefix + (i,))


@st.composite
def _mutated(draw, base):
    data = _copy(base)
    for _ in range(draw(st.sampled_from([1, 1, 1, 2, 3]))):
        places = [p for p in _paths(data) if p]
        place = draw(st.sampled_from(places))
        parent = data
        for k in place[:-1]:
            parent = parent[k]
        action = draw(st.sampled_from(["nudge", "nudge", "nudge", "replace", "replace", "delete", "add", "rename"]))
        last = place[-1]
        value = parent[last]
        if action == "nudge" and isinstance(value, (int, float)) and not isinstance(value, bool):
            # near the valid: the same kind of number, scaled or shifted
            factor = draw(st.sampled_from([0, 0.5, 0.9, 1.1, 2, 3, -1, 10, 100]))
            nudged = value * factor + draw(st.sampled_from([0, 0, 1, -1]))
            parent[last] = int(nudged) if isinstance(value, int) else float(nudged)
        elif action == "replace" or action == "nudge":
            parent[last] = draw(_values)
        elif action == "delete" and isinstance(parent, dict):
            del parent[last]
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=10))] = draw(_values)
        elif action == "rename" and isinstance(parent, dict):
            parent[str(last) + draw(st.sampled_from(["s", "_", "x", ""]))] = parent.pop(last)
        else:
            parent[last] = draw(_values)
    text = dumps(data)
    roll = draw(st.integers(0, 9))
    if roll == 0:  # now and then, damaged bytes rather than values
        cut = draw(st.integers(0, len(text)))
        text = text[:cut] + draw(st.sampled_from(["", "=", "[[", "\x00", "\"", "\n[patch]\n", "]]]"])) + text[cut:]
    elif roll == 1:  # or a value no parser should choke on, in place of one line's value
        lines = text.splitlines()
        i = draw(st.integers(0, len(lines) - 1))
        if " = " in lines[i]:
            lines[i] = lines[i].split(" = ")[0] + " = " + draw(st.sampled_from(_HOSTILE))
        text = "\n".join(lines) + "\n"
    return text


#: Raw TOML values that broke earlier readers: deep nesting, integers too long to convert,
#: extreme floats, and strings that are terminal escapes.
_HOSTILE = ["[" * 1000 + "]" * 1000, "9" * 4301, "1e308", "-1e308", "5e-324", "1e150", "nan",
            '"\u001b]0;x\u0007\u001b[2J"', "[[[[[[[[1]]]]]]]]", "{a = {b = {c = 1}}}"]


def hairstyles():
    return _mutated(BASE_STYLE)


def animations():
    return _mutated(BASE_ANIMATION)


def _copy(data):
    if isinstance(data, dict):
        return {k: _copy(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_copy(v) for v in data]
    return data


def dumps(data):
    """A small TOML writer: enough for what the strategies make (inline tables where a
    table sits inside an array, arrays of tables at the top levels)."""
    lines = []
    _table(lines, data, ())
    return "\n".join(lines) + "\n"


def _key(k):
    k = str(k)
    if k and all(c.isalnum() or c in "_-" for c in k) and k.isascii():
        return k
    return _string(k)


def _string(s):
    out = []
    for c in s:
        if c in '"\\':
            out.append("\\" + c)
        elif ord(c) < 0x20 or ord(c) == 0x7f:
            out.append(f"\\u{ord(c):04x}")
        elif 0xd800 <= ord(c) <= 0xdfff:
            out.append("?")
        else:
            out.append(c)
    return '"' + "".join(out) + '"'


def _value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def _is_tables(v):
    return isinstance(v, list) and v and all(isinstance(x, dict) for x in v)


def _table(lines, data, path):
    for k, v in data.items():
        if not isinstance(v, dict) and not _is_tables(v):
            lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in data.items():
        sub = path + (k,)
        name = ".".join(_key(p) for p in sub)
        if isinstance(v, dict):
            lines.append(f"[{name}]")
            _table(lines, v, sub)
        elif _is_tables(v):
            for item in v:
                lines.append(f"[[{name}]]")
                _table(lines, item, sub)


def run_in(folder, command, text, key_hairstyle=None):
    """Write ``text`` as ``f.toml`` in ``folder`` and run ``command`` on it; check the
    promises; leave the folder empty for the next example."""
    for old in folder.iterdir():
        old.unlink()
    (folder / "f.toml").write_text(text)
    if key_hairstyle is not None:
        (folder / "a.toml").write_text(key_hairstyle)
    out = folder / "out.npz"
    args = ["build", str(folder / "f.toml"), "-o", str(out), "-q"] if command == "build" else \
        ["check", str(folder / "f.toml")]
    result = CliRunner().invoke(main, args + list(FUZZ_LIMITS))
    assert result.exit_code in (0, 2), (text, result.output, result.exception)
    assert "Traceback" not in result.output and "internal error" not in result.output, (text, result.output)
    if result.exit_code == 2:
        assert result.output.startswith("Error: ") or result.output.startswith("Usage: "), result.output
        assert not out.exists()
    left = sorted(p.name for p in folder.iterdir()) if command == "build" else []
    expected = sorted(["f.toml"] + (["out.npz"] if result.exit_code == 0 else []) +
                      (["a.toml"] if key_hairstyle is not None else []))
    if command == "build":
        assert left == expected, (text, left)
