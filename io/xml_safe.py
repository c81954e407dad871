"""Safe XML reading: defusedxml parsing and element look-ups that fail with clear errors.

Files come from other labs and the internet, so they are read with ``defusedxml``'s
protections (no entity declarations, hence no entity expansion, and no external
entities): a first pass of expat, in C, with defusedxml's refusing handlers on the entity
and external-reference declarations (and nothing else, so it costs a fraction of the
parse), then -- only if nothing was refused -- ElementTree's C parser builds the tree.
This is the check ``defusedxml.ElementTree`` makes, without its pure-Python tree builder
(which took half the time of reading a model). Every failure -- a missing file,
broken XML, a missing required element, a number that is not a number -- raises one
:class:`~musclemotion.core.errors.InputFileError` naming the file and the element.

Element descriptions used in messages look like ``Body 'pelvis' > mass``; callers pass
``where`` (the description of the element being read).
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from xml.parsers import expat

import numpy as np
from defusedxml import DefusedXmlException, EntitiesForbidden, ExternalReferenceForbidden

from musclemotion.core.errors import InputFileError

_REQUIRED = object()

__all__ = [
    "child",
    "children",
    "describe",
    "find_text",
    "get_bool",
    "get_float",
    "get_floats",
    "get_int",
    "get_text",
    "parse_xml",
    "require_child",
]


_DECLARED_ENCODING = re.compile(rb"^(?:\xef\xbb\xbf)?\s*<\?xml[^>]*encoding=[\"']([A-Za-z0-9._-]+)")
_DOUBLE_COLON_TAG = re.compile(r"<(/?)([A-Za-z_][\w.-]*)::([A-Za-z_][\w.-]*)")


def parse_xml(path: str | os.PathLike) -> ET.Element:
    """Parse an XML file safely and return its root element.

    Two liberties OpenSim's own (TinyXML-based) reader also takes are allowed: text
    that is not valid UTF-8 is read as Windows-1252 (older model files carry Latin-1
    characters in their credits), and element names with ``::`` (OpenSim writes
    ``HuntCrossleyForce::ContactParametersSet``) are read with ``__`` instead.

    Raises
    ------
    InputFileError
        If the file is missing or unreadable, is not well-formed XML, or declares
        entities or external references (refused by defusedxml).
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError("file not found", path=path,
                             hint="Check the path and the file name.")
    try:
        data = path.read_bytes()
    except OSError as error:
        raise InputFileError(f"cannot read the file: {error.strerror or error}",
                             path=path) from None
    declared = _DECLARED_ENCODING.match(data[:200])
    codec = declared.group(1).decode("ascii") if declared else "utf-8-sig"
    try:
        text = data.decode("utf-8-sig" if codec.lower() in ("utf-8", "utf8") else codec)
    except (UnicodeDecodeError, LookupError):
        text = data.decode("cp1252", errors="replace")
    if "::" in text:
        text = _DOUBLE_COLON_TAG.sub(r"<\1\2__\3", text)
    try:
        _refuse_entities(text)
        # The tree holds no comments or processing instructions (as defusedxml's);
        # builtins as their factories save a Python call per comment.
        parser = ET.XMLParser(target=ET.TreeBuilder(comment_factory=str,
                                                    pi_factory=str.__add__))
        parser.feed(text)
        return parser.close()
    except DefusedXmlException as error:
        raise InputFileError(
            f"refused unsafe XML ({type(error).__name__})", path=path,
            hint="Remove the entity or external declarations from the file.",
        ) from None
    except ET.ParseError as error:
        raise InputFileError(f"broken XML: {error}", path=path,
                             hint="The file is not well-formed XML; is it complete?") from None


def _entity_declared(name, is_parameter_entity, value, base, sysid, pubid, notation_name):
    raise EntitiesForbidden(name, value, base, sysid, pubid, notation_name)


def _unparsed_entity_declared(name, base, sysid, pubid, notation_name):
    raise EntitiesForbidden(name, None, base, sysid, pubid, notation_name)


def _external_reference(context, base, sysid, pubid):
    raise ExternalReferenceForbidden(context, base, sysid, pubid)


def _refuse_entities(text: str) -> None:
    """Raise defusedxml's EntitiesForbidden or ExternalReferenceForbidden if ``text``
    declares an entity or refers to an external one (``DefusedXMLParser`` with
    ``forbid_entities`` and ``forbid_external``). Syntax errors are left to the parser
    that follows, which reports them as ``ET.ParseError``."""
    scanner = expat.ParserCreate(None, "}")
    scanner.EntityDeclHandler = _entity_declared
    scanner.UnparsedEntityDeclHandler = _unparsed_entity_declared
    scanner.ExternalEntityRefHandler = _external_reference
    try:
        scanner.Parse(text, True)
    except expat.ExpatError:
        pass


def describe(element: ET.Element) -> str:
    """``Tag 'name'`` (or just ``Tag`` when the element has no name)."""
    name = element.get("name")
    return f"{element.tag} '{name}'" if name else element.tag


def _join(where: str | None, tag: str) -> str:
    return f"{where} > {tag}" if where else tag


def child(element: ET.Element, tag: str) -> ET.Element | None:
    """The first direct child named ``tag``, or ``None``."""
    return element.find(tag)


def children(element: ET.Element | None, tag: str | None = None) -> list[ET.Element]:
    """Direct children (optionally only those named ``tag``); none for ``None``.
    Comments and processing instructions (whose tag is not a string) are left out."""
    if element is None:
        return []
    if tag is not None:
        return element.findall(tag)
    return [c for c in element if c.tag.__class__ is str]


def require_child(element: ET.Element, tag: str, *, path, where: str | None = None
                  ) -> ET.Element:
    """The first direct child named ``tag``; raises :class:`InputFileError` if absent."""
    found = element.find(tag)
    if found is None:
        raise _missing(element, tag, path, where)
    return found


def find_text(element: ET.Element, tag: str) -> str | None:
    """The stripped text of the first child named ``tag``; ``None`` if absent."""
    found = element.find(tag)
    if found is None:
        return None
    return (found.text or "").strip()


def _missing(element: ET.Element, tag: str, path, where: str | None) -> InputFileError:
    return InputFileError(f"required element <{tag}> is missing", path=path,
                          item=where or describe(element))


def _invalid(message: str, element: ET.Element, tag: str, path,
             where: str | None) -> InputFileError:
    return InputFileError(message, path=path, item=_join(where or describe(element), tag))


def _text_or_default(element: ET.Element, tag: str, default, path, where: str | None):
    """The stripped text of child ``tag``; ``None`` where it is absent and ``default`` is
    given, :class:`InputFileError` where it is absent and required."""
    text = find_text(element, tag)
    if text is None and default is _REQUIRED:
        raise _missing(element, tag, path, where)
    return text


def get_text(element: ET.Element, tag: str, default=_REQUIRED, *, path,
             where: str | None = None) -> str:
    """Text of child ``tag``; ``default`` if absent (an error if no default)."""
    text = _text_or_default(element, tag, default, path, where)
    return default if text is None else text


def get_floats(element: ET.Element, tag: str, n: int | None = None, default=_REQUIRED, *,
               path, where: str | None = None) -> np.ndarray:
    """Whitespace-separated numbers of child ``tag`` as a float array.

    ``n`` is the required count (``None``: any). ``inf``, ``infinity`` and ``nan`` in any
    case are accepted, as OpenSim writes them.
    """
    text = _text_or_default(element, tag, default, path, where)
    if text is None:
        return None if default is None else np.asarray(default, dtype=float)
    try:
        values = np.array([float(v) for v in text.replace(",", " ").split()], dtype=float)
    except ValueError:
        raise _invalid(f"expected numbers, found {text[:60]!r}", element, tag, path,
                       where) from None
    if n is not None and values.size != n:
        raise _invalid(f"expected {n} numbers, found {values.size}", element, tag, path, where)
    return values


def get_float(element: ET.Element, tag: str, default=_REQUIRED, *, path,
              where: str | None = None) -> float:
    """One number from child ``tag``."""
    text = _text_or_default(element, tag, default, path, where)
    if text is None:
        return default
    try:
        return float(text)
    except ValueError:
        raise _invalid(f"expected a number, found {text[:60]!r}", element, tag, path,
                       where) from None


def get_int(element: ET.Element, tag: str, default=_REQUIRED, *, path,
            where: str | None = None) -> int:
    """One integer from child ``tag``."""
    if find_text(element, tag) is None and default is not _REQUIRED:
        return default
    value = get_float(element, tag, path=path, where=where)
    if not np.isfinite(value) or value != int(value):
        raise _invalid(f"expected an integer, found {value}", element, tag, path, where)
    return int(value)


def get_bool(element: ET.Element, tag: str, default=_REQUIRED, *, path,
             where: str | None = None) -> bool:
    """``true``/``false`` (any case; also 1/0) from child ``tag``."""
    text = _text_or_default(element, tag, default, path, where)
    if text is None:
        return default
    low = text.lower()
    if low in ("true", "1", "yes"):
        return True
    if low in ("false", "0", "no"):
        return False
    raise _invalid(f"expected true or false, found {text[:60]!r}", element, tag, path, where)
