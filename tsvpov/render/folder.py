"""``tsvpov trace``'s input: a scene folder from elsewhere, copied privately and checked.

A scene folder may come from anyone. Before POV-Ray sees it, :func:`trace_folder` copies
its plain files into a private temporary folder, within bounds, and points the paths in
``scene.pov`` at the copy; POV-Ray renders the copy and never sees a path the user's folder
links to.
"""

import os
import re
import stat
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from tsvpov.render.image import require_images, write_image
from tsvpov.render.options import MAX_SIZE, RenderOptions
from tsvpov.render.pov import povray as pov
from tsvpov.render.pov.scene import HAIR, HEAD, SCENE, SETUP, View, framed_view
from tsvpov.render.trace import trace
from tsvpov.util.budget import Cost, Limits, check
from tsvpov.util.errors import TsvpovError, shown
from tsvpov.util.files import check_output, describe_os_error, read_regular, temporary_folder


#: What ``trace`` copies of a scene folder before POV-Ray sees it (it renders the copy):
#: at most this many bytes a file and in all, entries, and folders deep; ``scene.pov``,
#: whose paths are rewritten, at most :data:`SCENE_POV_LIMIT` bytes. A default scene's
#: hair include is about 30 bytes a segment: 240 MB at the ``scene_memory`` budget.
TRACE_FILE_LIMIT = 2**30
TRACE_TOTAL_LIMIT = 2 * 2**30
TRACE_ENTRIES = 10_000
TRACE_DEPTH = 8
SCENE_POV_LIMIT = 16 * 2**20
#: Absolute paths a scene may name besides its own folder's: POV-Ray's and the system's
#: read-only files (its include library, fonts), which the sandbox shows anyway.
SYSTEM_PATHS = ("/usr/",)


class SceneFolderError(TsvpovError):
    """A scene folder ``trace`` will not render: no ``scene.pov``, an entry that is not a
    plain file or folder, a path outside it, a size it does not say sensibly. Bad input."""

    exit_code = 2


def trace_folder(folder: str | os.PathLike[str], output: str | os.PathLike[str],
                 options: RenderOptions = RenderOptions(), *, width: int | None = None, height: int | None = None,
                 limits: Limits | None = None, progress: Callable[[str], object] | None = None,
                 warn: Callable[[str], object] | None = None) -> dict[str, float | None]:
    """``tsvpov trace``: render a scene folder from ``tsvpov scene`` into the image ``output``,
    in the same sandbox and with the same options as ``render``.

    The folder is first copied into a private temporary folder (:func:`copy_scene_folder`:
    plain files only, bounded, the paths in ``scene.pov`` pointed at the copy), and
    POV-Ray renders the copy: it never sees a path the user's folder links to.

    Parameters
    ----------
    options : RenderOptions
        All but the size: its ``width`` and ``height`` are replaced by the size chosen.
    width, height : int or None
        The image size; None takes the scene's (:func:`trace_size`).
    limits : Limits or None
        The budget the image's pixels count in (the default limits when None).
    warn : callable(str) or None
        Told of an image that will not look as asked (stretched, or ``--alpha`` unused).

    Returns
    -------
    dict
        Seconds spent: ``povray``; ``rays_per_pixel``; and the ``width`` and ``height`` traced.
    """
    warn = warn or (lambda message: None)
    given = Path(folder)
    if not given.is_dir():
        raise SceneFolderError(f"{shown(given, 200)}: is not a folder; give the folder `tsvpov scene` wrote.")
    if not os.path.lexists(given / SCENE):
        raise SceneFolderError(f"{shown(given, 200)}: has no {SCENE}; write a scene folder with `tsvpov scene "
                               f"HAIRSTYLE -o {shown(given, 200)}` first.")
    check_output(output, kind="image")
    with temporary_folder("trace") as copy:
        text = copy_scene_folder(given, copy)
        width, height, stretched = trace_size(framed_view(copy), width, height, source=given / SETUP)
        if stretched:
            warn(stretched)
        check("command line", [Cost("pixels", width * height, "--width and --height")], limits or Limits())
        options = replace(options, width=width, height=height)
        if options.alpha and not uses_alpha(text):
            warn(f"warning: {shown(given / SCENE, 200)} {ALPHA_UNUSED}")
        require_images()
        povray = pov.find_povray()
        t0 = time.perf_counter()
        try:
            pixels, rays = trace(povray, copy / SCENE, options, source=str(given / SCENE), progress=progress)
        except pov.PovRayError as e:  # its includes named as the user's, not the copy's
            raise pov.PovRayError(str(e).replace(f"{copy}/", f"{given}/")) from None
        seconds = time.perf_counter() - t0
    write_image(output, pixels)
    return {"povray": seconds, "rays_per_pixel": rays, "width": width, "height": height}


def copy_scene_folder(folder: str | os.PathLike[str], copy: str | os.PathLike[str]) -> bytes:
    """Copy the scene folder ``folder`` into the empty folder ``copy`` : the text of the
    copy's ``scene.pov`` (bytes), its paths rewritten.

    Only plain files and folders are copied, each file read once without following a link
    or blocking (:func:`~tsvpov.util.files.read_regular`); a link, FIFO, device or socket
    anywhere in it, a file over :data:`TRACE_FILE_LIMIT`, a folder over
    :data:`TRACE_TOTAL_LIMIT` or :data:`TRACE_ENTRIES` entries or :data:`TRACE_DEPTH` deep
    is refused with :class:`SceneFolderError`. ``scene.pov`` names its includes by absolute
    path: the copy's names the copy's files instead (:func:`point_at_copy`).
    """
    folder, copy = Path(folder), Path(copy)
    total = entries = 0
    pending = [(folder, copy, 0)]
    scene_text = None
    while pending:
        source, target, depth = pending.pop()
        try:
            with os.scandir(source) as it:
                listing = sorted(it, key=lambda e: e.name)
        except OSError as e:
            raise SceneFolderError(describe_os_error(e, shown(source, 200), "read")) from None
        for entry in listing:
            entries += 1
            path = Path(entry.path)
            if entries > TRACE_ENTRIES:
                raise SceneFolderError(f"{shown(folder, 200)}: holds more than {TRACE_ENTRIES:,} files and folders; "
                                       "a scene folder holds scene.pov and its includes. Trace a folder of just those.")
            try:
                st = entry.stat(follow_symlinks=False)
            except OSError as e:
                raise SceneFolderError(describe_os_error(e, shown(path, 200), "read")) from None
            if stat.S_ISLNK(st.st_mode):
                raise SceneFolderError(f"{shown(path, 200)}: is a symbolic link; trace renders only the plain files "
                                       "of a scene folder (a link may name any file of this machine). Copy the file "
                                       "itself into the folder.")
            if stat.S_ISDIR(st.st_mode):
                if depth + 1 > TRACE_DEPTH:
                    raise SceneFolderError(f"{shown(path, 200)}: folders nest more than {TRACE_DEPTH} deep in the "
                                           "scene folder; trace copies no deeper.")
                (target / entry.name).mkdir()
                pending.append((path, target / entry.name, depth + 1))
                continue
            if not stat.S_ISREG(st.st_mode):
                kind = ("a FIFO" if stat.S_ISFIFO(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode)
                        else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "not a file")
                raise SceneFolderError(f"{shown(path, 200)}: is {kind}, not a regular file; trace renders only the "
                                       "plain files of a scene folder. Remove it or put a file in its place.")
            top_scene = depth == 0 and entry.name == SCENE
            limit = SCENE_POV_LIMIT if top_scene else TRACE_FILE_LIMIT
            if total + min(st.st_size, limit + 1) > TRACE_TOTAL_LIMIT:
                raise SceneFolderError(f"{shown(folder, 200)}: holds more than {TRACE_TOTAL_LIMIT / 2**30:g} GiB; "
                                       "trace copies the scene folder before it renders it, and no more than that. "
                                       "Trace a folder of just scene.pov and its includes.")
            data = read_regular(path, limit=limit, what="scene file")
            total += len(data)
            if top_scene:
                scene_text = data = point_at_copy(data, folder, copy, source=path)
            try:
                with open(target / entry.name, "xb") as f:
                    f.write(data)
            except OSError as e:
                raise SceneFolderError(describe_os_error(e, shown(target / entry.name, 200))) from None
            del data
    if scene_text is None:
        raise SceneFolderError(f"{shown(folder, 200)}: has no {SCENE}; write a scene folder with `tsvpov scene "
                               f"HAIRSTYLE -o {shown(folder, 200)}` first.")
    return scene_text


_STRING = re.compile(rb'"(?:[^"\\\n]|\\.)*"')
_CODE_TOKEN = re.compile(rb'/\*|//|"')
_BLOCK_TOKEN = re.compile(rb"/\*|\*/")


def _lexemes(text):
    """The comments and strings of POV-Ray scene text ``text`` (bytes), in order : (kind,
    start, end) with kind ``"comment"`` or ``"string"`` (its quotes included). Block
    comments nest, as in POV-Ray; an unterminated string ends the scan (POV-Ray will say)."""
    i, depth, start = 0, 0, 0
    while True:
        if depth:
            m = _BLOCK_TOKEN.search(text, i)
            if m is None:
                yield "comment", start, len(text)
                return
            depth += 1 if m.group() == b"/*" else -1
            i = m.end()
            if not depth:
                yield "comment", start, i
            continue
        m = _CODE_TOKEN.search(text, i)
        if m is None:
            return
        if m.group() == b"/*":
            depth, start, i = 1, m.start(), m.end()
        elif m.group() == b"//":
            end = text.find(b"\n", m.end())
            i = len(text) if end < 0 else end
            yield "comment", m.start(), i
        else:
            s = _STRING.match(text, m.start())
            if s is None:
                return
            yield "string", s.start(), s.end()
            i = s.end()


#: The header's declarations of the generated includes and of the scene's own folder
#: (:func:`~tsvpov.render.pov.scene.scene_header`).
_HEADER_INCLUDE = re.compile(rb"#declare[ \t]+TSV_(Setup|Head|Hair)File[ \t]*=[ \t]*$")
_HEADER_FOLDER = re.compile(rb"#declare[ \t]+TSV_Folder[ \t]*=[ \t]*$")
_GENERATED = {b"Setup": SETUP, b"Head": HEAD, b"Hair": HAIR}


def point_at_copy(text: bytes, folder: str | os.PathLike[str], copy: str | os.PathLike[str], *,
                  source: str | os.PathLike[str]) -> bytes:
    """``scene.pov``'s text (bytes) with every absolute path inside ``folder`` pointing into
    ``copy`` instead : bytes.

    The header's ``TSV_SetupFile``, ``TSV_HeadFile`` and ``TSV_HairFile`` name the
    copy's ``tsv_setup.inc``, ``tsv_head.inc`` and ``tsv_hair.inc`` wherever they named
    them, and its ``TSV_Folder`` the copy (a folder that was moved or copied traces as it is). A path under
    :data:`SYSTEM_PATHS` is left as it is; any other absolute path (outside the folder,
    or out of it with ``..``) is refused with :class:`SceneFolderError` naming ``source``
    and its line. Paths are compared as written (``..`` resolved), with ``folder`` as
    given and with its links resolved.
    """
    folder = Path(folder)
    origins = dict.fromkeys(os.path.normpath(str(f)) for f in (folder.absolute(), folder.resolve()))
    out, last = [], 0
    for kind, start, end in _lexemes(text):
        literal = text[start + 1:end - 1]
        if kind != "string" or not literal.startswith(b"/"):
            continue
        path = os.path.normpath(os.fsdecode(literal))
        inside = next((o for o in origins if path == o or path.startswith(o.rstrip("/") + "/")), None)
        line_start = text.rfind(b"\n", 0, start) + 1
        header = _HEADER_INCLUDE.search(text, line_start, start)
        if header is not None and os.path.basename(path) == _GENERATED[header.group(1)]:
            # one of the header's own includes, wherever the folder was when it was written
            out += [text[last:start + 1], os.fsencode(str(Path(copy) / os.path.basename(path)))]
            last = end - 1
        elif _HEADER_FOLDER.search(text, line_start, start) is not None:
            # the header's name of the folder itself, wherever it was
            out += [text[last:start + 1], os.fsencode(str(copy))]
            last = end - 1
        elif inside is not None:
            new = str(copy) + path[len(inside.rstrip("/")):]
            out += [text[last:start + 1], os.fsencode(new)]
            last = end - 1
        elif not path.startswith(SYSTEM_PATHS):
            line = text.count(b"\n", 0, start) + 1
            raise SceneFolderError(
                f"{shown(source, 200)}: line {line} names {shown(os.fsdecode(literal), 120)}, outside the scene folder "
                f"{shown(folder, 200)}; trace renders only the folder's own files and POV-Ray's under /usr. Copy the "
                "file into the folder and name it there, or, for a folder that was moved, write the scene again "
                "with `tsvpov scene` (scene.pov names its includes by absolute path).")
    return b"".join(out) + text[last:] if out else text


#: What a template that never uses ``TSV_Alpha`` does to ``--alpha``.
ALPHA_UNUSED = ("does not use TSV_Alpha, so --alpha leaves every pixel opaque (alpha 1 everywhere); "
                "give its background `transmit TSV_Alpha`, as the default and hair-only templates do.")


def uses_alpha(text: str | bytes) -> bool:
    """Whether POV-Ray scene text (str or bytes) uses ``TSV_Alpha`` outside its comments."""
    data = text.encode("utf-8", "replace") if isinstance(text, str) else text
    code, last = [], 0
    for kind, start, end in _lexemes(data):
        if kind == "comment":
            code.append(data[last:start])
            last = end
    code.append(data[last:])
    return re.search(rb"\bTSV_Alpha\b", b" ".join(code)) is not None


def trace_size(view: View | None, width: int | None, height: int | None, *,
               source: str | os.PathLike[str]) -> tuple[int, int, str | None]:
    """The size ``trace`` renders a scene framed for ``view`` at : (width, height, warning).

    Given both, they are used; the warning (else None) says when their aspect is not the
    scene's, as the camera was framed for the scene's and the image is stretched. Given
    one, the other keeps the scene's aspect; given none, the scene's size. A scene that
    says no size is 512 × 512. A size the scene says that is not 1 to :data:`MAX_SIZE` is
    refused (:class:`SceneFolderError`, naming ``source``) unless both are given; so is a
    derived side over :data:`MAX_SIZE`.
    """
    if width is not None and height is not None:
        if view is None or not _sane(view):
            return width, height, None
        if round(width * view.height / view.width) != height and round(height * view.width / view.height) != width:
            return width, height, (f"warning: {width}x{height} is not the aspect of the scene's {view.width}x"
                                   f"{view.height}, which its camera is framed for, so the image is stretched; "
                                   "give only --width or --height to keep the aspect.")
        return width, height, None
    if view is None:
        return width or RenderOptions().width, height or RenderOptions().height, None
    if not _sane(view):
        raise SceneFolderError(f"{shown(source, 200)}: the scene says it is framed for {_side(view.width)} by "
                               f"{_side(view.height)} pixels, not a size from 1 to {MAX_SIZE} a side; give both "
                               "--width and --height, or write the scene again with `tsvpov scene`.")
    if width is None and height is None:
        return view.width, view.height, None
    if width is not None:
        height = max(1, round(width * view.height / view.width))
        name, side = "height", height
    else:
        assert height is not None  # not both None: that returned above
        width = max(1, round(height * view.width / view.height))
        name, side = "width", width
    if side > MAX_SIZE:
        raise SceneFolderError(f"{shown(source, 200)}: at the scene's aspect ({view.width}x{view.height}) that makes "
                               f"the {name} {side:,} pixels, over {MAX_SIZE}; give both --width and --height, or a "
                               "smaller size.")
    return width, height, None


def _sane(view):
    return 1 <= view.width <= MAX_SIZE and 1 <= view.height <= MAX_SIZE


def _side(n):
    return f"{n:,}" if n < 10**12 else "(over 10^12)"
