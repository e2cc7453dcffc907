"""Checked TOML: the reader behind hairstyle and animation files.

Every value is read through a :class:`Table`, whose getters check its type and range and,
on any problem, raise :class:`~tsvpov.util.errors.HairstyleError` naming the file, the key path
(``patch[2].comb[0].teeth``, indices from 0), what is wrong and what to do. Keys nobody
asked for are rejected with a "did you mean", and so is a required key that is missing
while a near spelling of it is present.

:func:`read` also recognises the other files tsvpov makes or reads (``.npz``, ``.hair``,
``.obj``, images) and the other kind of TOML file, so that passing the wrong file to a
command says what the file is and which command takes it.
"""

import difflib
import math
import os
import re
import tomllib
from collections.abc import Collection, Iterable
from pathlib import Path
from typing import Any, Literal, NoReturn, Self, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.util.constants import MAX_COORDINATE, MAX_INPUT_BYTES, MIN_COORDINATE
from tsvpov.util.errors import HairstyleError, key_part, shown

#: The default of a key that must be given. Typed Any so that it may stand in for the
#: default of any getter, whose parameter then says what a default is (``default: float``).
MISSING: Any = object()

#: A file named inside a hairstyle or animation file: a plain relative path. Files may
#: come from strangers, so ``..`` is refused separately and the path stays in the folder.
RELATIVE_PATH = re.compile(r"[A-Za-z0-9_.][A-Za-z0-9_./-]{0,200}")

#: The kinds of TOML file.
FileKind = Literal["hairstyle", "animation"]
#: The two kinds of TOML file: the table only that kind has, and what takes it.
KINDS: dict[FileKind, tuple[str, str]] = {
    "hairstyle": ("patch", "`tsvpov render`, `build` and `check` take it, and an animation names it in a [[key]]"),
    "animation": ("key", "`tsvpov animate` renders it"),
}

#: Binary files tsvpov writes or reads, by their first bytes.
_MAGIC = (
    (b"PK\x03\x04", "a NumPy .npz archive (strands written by `tsvpov build`); `tsvpov stats` reads it"),
    (b"HAIR", "a .hair file of strands (Cem Yuksel's format, written by `tsvpov build` for other tools)"),
    (b"\x89PNG", "a PNG image"),
    (b"v/1\x01", "an OpenEXR image"),
    (b"II*\x00", "a TIFF image"),
    (b"MM\x00*", "a TIFF image"),
    (b"GIF8", "a GIF image"),
    (b"PXR-USDC", "a binary USD file (.usdc or .usd), an output of `tsvpov build`; open it in usdview, Blender "
                  "or another USD reader"),
    (b"#usda", "a USD text file (.usda), an output of `tsvpov build`; open it in usdview, Blender or another "
               "USD reader"),
    (b"glTF", "a glTF binary mesh (.glb): a hairstyle names a head mesh as render.head, beside it"),
    (b"ply\n", "a PLY mesh: a hairstyle names a head mesh as render.head, beside it"),
    (b"ply\r\n", "a PLY mesh: a hairstyle names a head mesh as render.head, beside it"),
)
_OBJ_LINE = re.compile(r"(v|vn|vt|f|l|g|o|usemtl|mtllib)\s[^=]*$")
#: How much of a file is read to tell what it is, before its size is held against it.
_SNIFF_BYTES = 64 * 2**10
#: Files told by their extension alone: a binary STL has no signature.
_SUFFIXES = {
    ".stl": "an STL mesh: a hairstyle names a head mesh as render.head, beside it",
    ".pov": "a POV-Ray scene file, such as a template: `tsvpov render --template FILE` takes a template, and "
            "`tsvpov trace` renders a scene folder written by `tsvpov scene`",
    ".inc": "a POV-Ray include file (a scene folder's part): `tsvpov trace` renders the scene folder it is in",
}
_POV_LINE = re.compile(r"\s*(#(include|declare|version|local|macro)\b|(camera|light_source|sphere_sweep|global_settings)\s*\{)")


def read(path: str | os.PathLike[str], *, kind: FileKind) -> tuple["Table", str]:
    """Read and parse a TOML file of ``kind`` ("hairstyle" or "animation") : (Table, its text)."""
    path = Path(path)
    try:
        if not path.is_file():  # a FIFO or a device would hang or never end
            what: str | None = "does not exist" if not path.exists() else "is not a regular file"
            raise HairstyleError(path, "", f"cannot read the file: it {what}. Give {_a(kind)} file (TOML).")
        size = path.stat().st_size
        with open(path, "rb") as f:
            start = f.read(_SNIFF_BYTES)
        what = _identify(path, start)
        if what is not None:
            raise HairstyleError(path, "", f"is {what}, not {_a(kind)} file (TOML).")
        if size > MAX_INPUT_BYTES:
            raise HairstyleError(path, "", f"is {size / 2**20:.1f} MiB; {_a(kind)} file is a few kilobytes "
                                           f"of TOML, and at most {MAX_INPUT_BYTES // 2**20} MiB are read.")
        raw = path.read_bytes()
    except OSError as e:
        raise HairstyleError(path, "", f"cannot read the file ({e.strerror}).") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise HairstyleError(path, "", f"is not UTF-8 text (byte {e.start}), so not {_a(kind)} file; "
                                       "save it as UTF-8 TOML.") from None
    try:
        data = _parse(text)
    except tomllib.TOMLDecodeError as e:
        if _looks_like_pov(text):
            raise HairstyleError(path, "", f"is {_SUFFIXES['.pov']}, not {_a(kind)} file (TOML).") from None
        raise HairstyleError(path, "", f"is not valid TOML: {e}. Fix the syntax there.") from None
    own, _ = KINDS[kind]
    for other, (table, takes) in KINDS.items():
        if other != kind and table in data and own not in data:
            raise HairstyleError(path, "", f"is {_a(other)} file (it has [[{table}]] tables and no "
                                           f"[[{own}]]), not {_a(kind)} file; {takes}.")
    return Table(str(path), "", data), text


def kind_of(path: str | os.PathLike[str]) -> FileKind:
    """"animation" for a readable TOML file with [[key]] tables and no [[patch]], else
    "hairstyle" (whose reader then reports whatever else is wrong with the file)."""
    try:
        path = Path(path)
        if not path.is_file() or path.stat().st_size > MAX_INPUT_BYTES:
            return "hairstyle"
        data = _parse(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return "hairstyle"
    return "animation" if "key" in data and "patch" not in data else "hairstyle"


def loads(text: str, *, source: str) -> "Table":
    """TOML text as a checked :class:`Table`."""
    try:
        data = _parse(text)
    except tomllib.TOMLDecodeError as e:
        raise HairstyleError(source, "", f"is not valid TOML: {e}. Fix the syntax there.") from None
    return Table(source, "", data)


def _parse(text: str) -> dict[str, Any]:
    """``tomllib.loads``, with its failures on hostile input (nesting too deep for the
    parser, integers too long to convert) as ordinary syntax errors."""
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise tomllib.TOMLDecodeError("arrays or tables are nested too deeply") from None
    except ValueError as e:
        if isinstance(e, tomllib.TOMLDecodeError):
            raise
        raise tomllib.TOMLDecodeError(f"a value cannot be read ({shown(e, 100)})") from None


def _a(kind: str) -> str:
    return f"an {kind}" if kind[0] in "aeiou" else f"a {kind}"


def _identify(path: Path, start: bytes) -> str | None:
    """What a file other than TOML is, from its first bytes ``start`` and its extension,
    worded for "is …, not a hairstyle file" : str, or None for (possibly) TOML."""
    for magic, what in _MAGIC:
        if start.startswith(magic):
            return what
    suffix = path.suffix.lower()
    if suffix in _SUFFIXES:
        return _SUFFIXES[suffix]
    text = start.decode("utf-8", "replace")
    if len(start) == _SNIFF_BYTES:  # the last line may be cut
        text = text[:text.rfind("\n") + 1]
    if _looks_like_obj(text):
        return ("a Wavefront OBJ file: strands written by `tsvpov build`, or a mesh, which a hairstyle names "
                "as render.head, beside it")
    return None


def _looks_like_pov(text: str) -> bool:
    """POV-Ray SDL (asked only of text that is not TOML: ``#include`` is a TOML comment)."""
    lines = [l for l in text.splitlines()[:50] if l.strip() and not l.lstrip().startswith("//")]
    return bool(lines) and bool(_POV_LINE.match(lines[0]))


def _looks_like_obj(text: str) -> bool:
    lines = [l for l in text.splitlines()[:50] if l.strip() and not l.startswith("#")]
    return bool(lines) and all(_OBJ_LINE.match(l) for l in lines)


class Table:
    """A TOML table being read: typed getters that name the key path in errors.

    Parameters
    ----------
    source : str
        The file, for messages.
    path : str
        This table's key path in the file ("" for the top level).
    data : dict
        The table as parsed: str keys, or int ones for a list read item by item
        (:meth:`of_list`).
    """

    def __init__(self, source: str, path: str, data: dict[Any, Any]) -> None:
        self.source, self.path, self.data = source, path, data
        self.used: set[str | int] = set()

    @classmethod
    def of_list(cls, source: str, path: str, items: Iterable[Any]) -> Self:
        """A list read item by item, its items keyed by index: ``path[i]``."""
        return cls(source, path, dict(enumerate(items)))

    def key(self, name: str | int) -> str:
        if isinstance(name, int):
            return f"{self.path}[{name}]"
        return f"{self.path}.{key_part(name)}" if self.path else key_part(name)

    def fail(self, name: str | int | None, message: str) -> NoReturn:
        raise HairstyleError(self.source, self.path if name in (None, "") else self.key(name), message)

    def given(self, name: str) -> bool:
        """Whether the file gives ``name`` (it then counts as a known key)."""
        self.used.add(name)
        return name in self.data

    def raw(self, name: str | int, default: Any, expected: str) -> Any:
        """The value as written, or ``default``; a missing required key is an error that
        points at a near spelling of it in the file, if there is one."""
        self.used.add(name)
        if name in self.data:
            return self.data[name]
        if default is MISSING:
            strangers = [k for k in self.data if isinstance(k, str) and k not in self.used]
            close = _near(name, strangers) if isinstance(name, str) else None
            hint = f" The file has {shown(repr(close))}: did you mean {name!r}?" if close else ""
            self.fail(name, f"is required: give {expected}.{hint}")
        return default

    @overload
    def number(self, name: str | int, default: int = MISSING, *, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False, integer: Literal[True]) -> int: ...
    @overload
    def number(self, name: str | int, default: float = MISSING, *, lo: float | None = None,
               hi: float | None = None, lo_open: bool = False, integer: Literal[False] = False) -> float: ...
    @overload
    def number(self, name: str | int, default: float = MISSING, *, lo: float | None = None,
               hi: float | None = None, lo_open: bool = False, integer: bool) -> int | float: ...

    def number(self, name: str | int, default: float = MISSING, *, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False, integer: bool = False) -> float:
        kind = "an integer" if integer else "a number"
        value = self.raw(name, default, kind)
        if name not in self.data:
            return default
        ok = isinstance(value, int) if integer else isinstance(value, (int, float))
        if not ok or isinstance(value, bool):
            self.fail(name, f"must be {kind}, not {describe(value)}.")
        if not integer:
            self._magnitude(name, value)
        got = shown(_short_repr(value), 30)
        if lo is not None and (value <= lo if lo_open else value < lo):
            self.fail(name, f"must be {'>' if lo_open else '>='} {lo}, got {got}.")
        if hi is not None and value > hi:
            self.fail(name, f"must be <= {hi}, got {got}.")
        return int(value) if integer else float(value)

    def _magnitude(self, name: str | int, value: float) -> None:
        """Non-integer numbers must be finite, 0 or of a size geometry can work with."""
        if isinstance(value, int) and abs(value) > MAX_COORDINATE:
            self.fail(name, f"must be 0 or between {MIN_COORDINATE:g} and {MAX_COORDINATE:g} in size, "
                            f"got {shown(_short_repr(value), 30)}.")
        if not math.isfinite(value):
            self.fail(name, f"must be finite, not {value}.")
        if value != 0 and not MIN_COORDINATE <= abs(value) <= MAX_COORDINATE:
            self.fail(name, f"must be 0 or between {MIN_COORDINATE:g} and {MAX_COORDINATE:g} in size, got {value:g}.")

    def boolean(self, name: str, default: bool) -> bool:
        value = self.raw(name, default, "true or false")
        if not isinstance(value, bool):
            self.fail(name, f"must be true or false, not {describe(value)}.")
        return value

    def string(self, name: str, default: str, pattern: re.Pattern[str], explain: str) -> str:
        value = self.raw(name, default, "a string")
        if not isinstance(value, str):
            self.fail(name, f"must be a string, not {describe(value)}.")
        if not pattern.fullmatch(value):
            self.fail(name, f"{shown(repr(value))} is not allowed: {explain}.")
        return value

    def choice(self, name: str, default: str, choices: Collection[str]) -> str:
        value = self.raw(name, default, f"one of {', '.join(choices)}")
        if not isinstance(value, str) or value not in choices:
            self.fail(name, f"{shown(repr(value))} is not one of {', '.join(choices)}.")
        return value

    def file(self, name: str, default: str = MISSING, *, owner: str, noun: str = "file",
             suffixes: Collection[str] | None = None, special: Collection[str] = ()) -> Path | str:
        """A file beside this table's file, named by a plain relative path : Path.

        The file may come from a stranger, so the path must stay inside the folder of
        :attr:`source` (the working directory for text without a file): relative, plain
        characters, no ``..``. A value in ``special`` (such as "default") is returned as
        the string it is. ``owner`` ("hairstyle") and ``noun`` ("mesh file") word the errors.
        """
        words = " or ".join([f'"{s}"' for s in special] + ["a relative path of letters, digits, "
                                                            "'_', '-', '.' and '/'"])
        value = self.string(name, default, RELATIVE_PATH, f"use {words}")
        if value in special:
            return value
        rel = Path(value)
        if ".." in rel.parts:
            self.fail(name, f"{value!r} leaves the {owner}'s folder; put the {noun} beside the {owner} file.")
        if suffixes is not None and rel.suffix.lower() not in suffixes:
            self.fail(name, f"{value!r} is not a {noun} this reads; use one of {', '.join(suffixes)}.")
        base = Path(self.source).parent if Path(self.source).is_file() else Path.cwd()
        path = base / rel
        if not path.is_file():
            self.fail(name, f"{path} does not exist.")
        real, root = path.resolve(), base.resolve()
        if root not in real.parents:  # a link that leads out of the folder
            self.fail(name, f"{value!r} is a link to {shown(real, 120)}, outside the {owner}'s folder; put the "
                            f"{noun} itself beside the {owner} file.")
        return real

    # A vector of 2 or 3 numbers is typed as the pair or triple it is (a range, a point, a colour).
    @overload
    def vector(self, name: str, default: Iterable[int], size: Literal[3], *, lo: float | None = None,
               hi: float | None = None, integer: Literal[True]) -> tuple[int, int, int]: ...
    @overload
    def vector(self, name: str, default: Iterable[float], size: Literal[2], *, lo: float | None = None,
               hi: float | None = None, integer: Literal[False] = False) -> tuple[float, float]: ...
    @overload
    def vector(self, name: str, default: Iterable[float], size: Literal[3], *, lo: float | None = None,
               hi: float | None = None, integer: Literal[False] = False) -> tuple[float, float, float]: ...
    @overload
    def vector(self, name: str, default: Iterable[float], size: int, *, lo: float | None = None,
               hi: float | None = None, integer: bool = False) -> tuple[float, ...]: ...

    def vector(self, name: str, default: Iterable[float], size: int, *, lo: float | None = None,
               hi: float | None = None, integer: bool = False) -> tuple[float, ...]:
        value = self.raw(name, default, f"a list of {size} numbers")
        if name not in self.data:
            return tuple(default)
        if not isinstance(value, list) or len(value) != size:
            self.fail(name, f"must be a list of {size} numbers, not {describe(value)}.")
        items = Table.of_list(self.source, self.key(name), value)
        return tuple(items.number(i, lo=lo, hi=hi, integer=integer) for i in range(size))

    def points(self, name: str | int, dim: int, default: ArrayLike = MISSING, *,
               min_count: int = 2) -> NDArray[np.float64]:
        what = f"a list of at least {min_count} points, each [{', '.join('xyz'[:dim] if dim == 3 else 'st')}]"
        value = self.raw(name, default, what)
        if name not in self.data:
            return np.asarray(default, dtype=np.float64)
        if not isinstance(value, list) or len(value) < min_count:
            self.fail(name, f"must be {what}, not {describe(value)}.")
        out = np.empty((len(value), dim))
        for i, p in enumerate(value):
            if not isinstance(p, list) or len(p) != dim or not all(
                isinstance(c, (int, float)) and not isinstance(c, bool) for c in p
            ):
                raise HairstyleError(
                    self.source, f"{self.key(name)}[{i}]",
                    f"must be a point of {dim} finite numbers, not {describe(p)}.",
                )
            point = Table.of_list(self.source, f"{self.key(name)}[{i}]", p)
            for j, c in enumerate(p):
                if isinstance(c, int) and abs(c) > MAX_COORDINATE:
                    point.fail(j, f"must be at most {MAX_COORDINATE:g} in size, got {shown(c, 20)}.")
                if isinstance(c, float):
                    point._magnitude(j, c)
            out[i] = p
        return out

    def table(self, name: str) -> "Table":
        value = self.raw(name, {}, "a table")
        if not isinstance(value, dict):
            self.fail(name, f"must be a table ([{self.key(name)}]), not {describe(value)}.")
        return Table(self.source, self.key(name), value)

    def tables(self, name: str, *, required: bool = False) -> list["Table"]:
        value = self.raw(name, MISSING if required else [], f"one or more [[{self.key(name)}]] tables")
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            self.fail(name, f"must be an array of tables ([[{self.key(name)}]]), not {describe(value)}.")
        if required and not value:
            self.fail(name, f"needs at least one [[{self.key(name)}]] table.")
        return [Table(self.source, f"{self.key(name)}[{i}]", v) for i, v in enumerate(value)]

    def done(self) -> None:
        """Reject keys nobody asked for: they are almost always typos."""
        for name in self.data:
            if name not in self.used:
                close = _near(name, sorted(self.used)) if isinstance(name, str) else None
                hint = f" Did you mean {close!r}?" if close else ""
                self.fail(name, f"is not a known key here.{hint} Known keys: "
                                f"{', '.join(sorted(str(k) for k in self.used))}.")


def _near(name: str, candidates: Iterable[object]) -> str | None:
    """The candidate ``name`` is most likely a misspelling of, or None: one that differs in
    case only first (``U1`` for ``u1``, which difflib finds too far), then a close one."""
    same = [c for c in candidates if isinstance(c, str) and c.lower() == name.lower()]
    if same:
        return same[0]
    lower = {c.lower(): c for c in candidates if isinstance(c, str)}
    close = difflib.get_close_matches(name.lower(), list(lower), n=1)
    return lower[close[0]] if close else None


def describe(value: object) -> str:
    """A short description of a TOML value for messages: its kind and (part of) its text."""
    kind = {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list", dict: "a table"}.get(type(value), type(value).__name__)
    return f"{kind} {shown(_short_repr(value), 40)}"


def _short_repr(value: object, depth: int = 0) -> str:
    """``repr`` of the start of a value: deeply nested or huge values are cut, not walked."""
    if isinstance(value, (list, dict)):
        if depth >= 3:
            return "[…]" if isinstance(value, list) else "{…}"
        if isinstance(value, dict):
            inner = [f"{shown(k, 20)!r} = {_short_repr(v, depth + 1)}" for k, v in list(value.items())[:4]]
        else:
            inner = [_short_repr(v, depth + 1) for v in value[:4]]
        text = ", ".join(inner) + (", …" if len(value) > 4 else "")
        return "{" + text + "}" if isinstance(value, dict) else "[" + text + "]"
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**30:
        return "a very large integer"
    return repr(value[:60]) if isinstance(value, str) else repr(value)
