"""Templates: the POV-Ray scene files a render starts from, resolved once by name or path.

A :class:`Template` keeps the name the user gave, the file it came from and its text, so
that render workers need no file of it and POV-Ray's errors can be reported against the
user's own file and line, wherever the render ran.
"""

from dataclasses import dataclass
from pathlib import Path

from tsvpov.util.errors import TsvpovError

#: A link to the repository's templates/ (a copy inside an installed wheel).
TEMPLATES = Path(__file__).resolve().parents[2] / "templates"  # tsvpov/templates
#: The template line that keeps the hair the head hides in the scene.
KEEP_HIDDEN_HAIR = "// tsvpov: keep hidden hair"
#: The texture layer a template lays on the head for the hair's shadow (tsv_head.inc).
SKIN_SHADOW = "TSV_HairShadow"


class TemplateError(TsvpovError):
    """The template named is neither bundled nor a readable file: bad input."""

    exit_code = 2


@dataclass(frozen=True)
class Template:
    """A resolved template.

    Attributes
    ----------
    name : str
        As the user gave it: a bundled template's name or a path.
    path : str
        The file it was read from, named in POV-Ray's error messages.
    text : str
    """

    name: str
    path: str
    text: str

    @property
    def keeps_hidden_hair(self) -> bool:
        """The template asks for the hair the head hides from the camera to be written too,
        with a line ``// tsvpov: keep hidden hair`` (its floor catches the hair's shadow, or
        a mirror shows it); otherwise baked renders leave that hair out."""
        return any(line.strip().lower() == KEEP_HIDDEN_HAIR for line in self.text.splitlines())

    @property
    def shadows_skin(self) -> bool:
        """The template lays ``TSV_HairShadow`` on the head (outside a comment): the hair's
        shadow on it then comes from tsvpov's light maps when there are any, and the hair
        casts none in POV-Ray; otherwise POV-Ray shadows the head with the hair as opaque."""
        return any(SKIN_SHADOW in line.partition("//")[0] for line in self.text.splitlines())

    @property
    def description(self) -> str:
        """The template's first comment paragraph, without its ``tsvpov template "x":``."""
        words = []
        for line in self.text.splitlines():
            if not line.startswith("//"):
                break
            line = line[2:].strip()
            if not line:
                break
            words.append(line)
        text = " ".join(words)
        prefix, sep, rest = text.partition(":")
        return rest.strip() if sep and prefix.startswith("tsvpov template") else text


def bundled_templates() -> dict[str, Path]:
    """Bundled templates by name : dict of str to Path."""
    return {p.stem: p for p in sorted(TEMPLATES.glob("*.pov"))}


def resolve_template(spec: str) -> Template:
    """A bundled template's name, or a path to a POV-Ray scene file : Template."""
    bundled = bundled_templates()
    path = bundled.get(spec) or Path(spec)
    if not path.is_file():
        names = ", ".join(bundled) or "none found"
        raise TemplateError(f"template {spec!r} is neither a bundled template ({names}) nor a file; "
                            "give one of those names or the path of a POV-Ray scene file.")
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise TemplateError(f"{path}: cannot read the template ({e.strerror}).") from None
    return Template(str(spec), str(path), text)
