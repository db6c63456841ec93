"""What a reference depends on, hashed: the files a Mitsuba scene loads (:func:`scene_files`), their
content (:func:`scene_fingerprint`) and the canonical JSON that keys are hashed from
(:func:`canonical_json`).  Used by the reference cache (:mod:`localshade.reference.cache`), the
reference service (:mod:`localshade.reference.service`) and the study's cell hashes.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Mapping

from localshade.errors import InputError

__all__ = ["SceneFile", "scene_files", "scene_fingerprint", "canonical_json", "canon", "param_text", "sha256_file"]

#: Bumped when the fingerprint recipe changes.
FORMAT = 1
_CHUNK = 1 << 20


# ---- what a scene depends on ----------------------------------------------------------------

_PARAM_REF = re.compile(r"\$([A-Za-z_][A-Za-z0-9_]*)")


@dataclasses.dataclass(frozen=True)
class SceneFile:
    kind: str        # "xml" (the scene or an <include>) or "file"
    written: str     # the name as written in the XML, $params substituted
    path: Path       # resolved absolute path
    source: Path     # the XML file that names it
    element: str     # e.g. "shape 'teapot' (ply)" for messages


def _describe(el: ET.Element, parent: ET.Element | None) -> str:
    owner = parent if el.tag in ("string", "spectrum") and parent is not None else el
    ident = owner.get("id")
    kind = owner.get("type")
    return f"{owner.tag}" + (f" '{ident}'" if ident else "") + (f" ({kind})" if kind else "")


def scene_files(scene_path: str | os.PathLike,
                params: Mapping[str, object] | None = None) -> list[SceneFile]:
    """Every file the Mitsuba scene ``scene_path`` loads, in document order, the scene first.

    Follows ``<include filename=…>`` recursively, ``<string name="filename" value=…>`` and any
    other ``filename`` attribute (e.g. ``<spectrum filename=…>``), substituting ``$name`` from
    ``params`` and the scene's ``<default name=… value=…>`` (given values win, as in Mitsuba).
    Names resolve as Mitsuba's file resolver does: against the ``<path value=…>`` folders (the
    latest first), then the scene's folder; a name found only beside the XML file that mentions
    it is accepted too.  A missing file raises :class:`InputError` naming the scene and the file.
    """
    scene = Path(os.path.abspath(scene_path))
    if not (_exists(scene) and scene.is_file()):
        raise InputError(scene, "no such scene file")
    values: dict[str, str] = {k: param_text(v) for k, v in (params or {}).items()}
    search: list[Path] = [scene.parent]     # Mitsuba appends the scene's folder
    refs: list[SceneFile] = [SceneFile("xml", scene.name, scene, scene, "scene")]
    pending: list[tuple[str, Path, str]] = []  # (written, source, element), resolved at the end

    def where(source: Path) -> str:
        return "" if source == scene else f"{os.path.relpath(source, scene.parent)}: "

    def subst(text: str, source: Path, el: ET.Element, parent) -> str:
        def one(m: re.Match) -> str:
            if m.group(1) not in values:
                raise InputError(scene, f"{where(source)}{_describe(el, parent)} uses "
                                        f"${m.group(1)}, which has no <default> and was not given")
            return values[m.group(1)]
        return _PARAM_REF.sub(one, text)

    def resolve(name: str, source: Path) -> Path | None:
        p = Path(name).expanduser()
        if p.is_absolute():
            return p if _exists(p) else None
        for base in search + [source.parent]:
            if _exists(base / p):
                return Path(os.path.abspath(base / p))
        return None

    def visit(xml_path: Path, depth: int) -> None:
        if depth > 15:
            raise InputError(scene, f"{where(xml_path)}<include> nested more than 15 deep")
        try:
            data = xml_path.read_bytes()
            try:
                root = ET.fromstring(data)
            except ET.ParseError:
                # Mitsuba's parser (pugixml) accepts comments holding "--", which expat refuses;
                # comments carry no files or values, so they are dropped before parsing again
                root = ET.fromstring(re.sub(rb"<!--.*?-->", b"", data, flags=re.S))
        except ET.ParseError as exc:
            raise InputError(scene, f"{where(xml_path)}not well-formed XML ({exc})") from None
        except OSError as exc:
            raise InputError(scene, f"{where(xml_path)}cannot read ({exc.strerror or exc})") from None
        parents = {c: p for p in root.iter() for c in p}
        for el in root.iter():
            parent = parents.get(el)
            if el.tag == "default":
                name, value = el.get("name"), el.get("value")
                if name and value is not None:
                    values.setdefault(name, value)
            elif el.tag == "path" and el.get("value") is not None:
                value = subst(el.get("value"), xml_path, el, parent)
                folder = Path(value).expanduser()
                if not folder.is_absolute():
                    folder = xml_path.parent / folder
                    if not (_exists(folder) and folder.is_dir()):
                        folder = resolve(value, xml_path) or folder
                if not (_exists(folder) and folder.is_dir()):
                    raise InputError(scene, f"{where(xml_path)}<path> folder '{value}' not found")
                search.insert(0, Path(os.path.abspath(folder)))
            elif el.tag == "include" and el.get("filename") is not None:
                written = subst(el.get("filename"), xml_path, el, parent)
                found = resolve(written, xml_path)
                if found is None or not found.is_file():
                    raise InputError(scene, f"{where(xml_path)}included file '{written}' not found "
                                            f"(looked in {', '.join(map(str, search))})")
                refs.append(SceneFile("xml", written, found, xml_path, "include"))
                visit(found, depth + 1)
            elif el.tag == "string" and el.get("name") == "filename" and el.get("value") is not None:
                pending.append((subst(el.get("value"), xml_path, el, parent), xml_path,
                                _describe(el, parent)))
            elif el.get("filename") is not None:
                pending.append((subst(el.get("filename"), xml_path, el, parent), xml_path,
                                _describe(el, parent)))

    visit(scene, 0)
    for written, source, element in pending:  # plugins resolve after all <path>s are known
        found = resolve(written, source)
        if found is None or not found.is_file():
            raise InputError(scene, f"{where(source)}{element} references '{written}', "
                                    f"which was not found (looked in {', '.join(map(str, search))})")
        refs.append(SceneFile("file", written, found, source, element))
    return refs


def _exists(p: Path) -> bool:
    try:
        return p.exists()
    except (OSError, ValueError):  # a name too long, an embedded NUL
        return False


def param_text(v: object) -> str:
    """A scene ``$parameter`` value as the text Mitsuba's loader takes (booleans ``true``/``false``:
    ``str(True)`` is refused)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def sha256_file(path: Path) -> tuple[str, int]:
    h = hashlib.sha256()
    n = 0
    with open(path, "rb") as f:
        while chunk := f.read(_CHUNK):
            h.update(chunk)
            n += len(chunk)
    return h.hexdigest(), n


def scene_fingerprint(scene_path: str | os.PathLike,
                      params: Mapping[str, object] | None = None) -> str:
    """SHA-256 (hex) over the scene XML, every file it loads (see :func:`scene_files`) and
    ``params``.

    Files enter by the name written in the XML and their content, not their absolute path, so
    two checkouts of one scene share a fingerprint; any byte change in any file changes it.
    """
    h = hashlib.sha256(f"localshade-scene-{FORMAT}\0".encode())
    h.update(canonical_json({k: param_text(v) for k, v in (params or {}).items()}).encode())
    for ref in scene_files(scene_path, params):
        digest, size = sha256_file(ref.path)
        h.update(f"\0{ref.kind}\0{ref.written}\0{size}\0{digest}".encode())
    return h.hexdigest()


# ---- canonical JSON -----------------------------------------------------------------------------------

def canon(obj: object) -> object:
    if obj is None or isinstance(obj, (bool, str, int)):
        return obj
    if isinstance(obj, float):
        if obj != obj or obj in (float("inf"), float("-inf")):
            raise ValueError(f"cannot hash a non-finite float ({obj})")
        return obj
    if isinstance(obj, os.PathLike):
        return Path(obj).as_posix()
    if isinstance(obj, Mapping):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise TypeError(f"keys must be strings, got {type(k).__name__} {k!r}")
            out[k] = canon(v)
        return out
    if isinstance(obj, (list, tuple)):
        return [canon(v) for v in obj]
    if isinstance(obj, (set, frozenset)):
        return sorted((canon(v) for v in obj), key=lambda v: json.dumps(v, sort_keys=True))
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return canon(dataclasses.asdict(obj))
    if hasattr(obj, "tolist"):  # numpy scalars and arrays
        return canon(obj.tolist())
    raise TypeError(f"cannot put a {type(obj).__name__} into a cache key or meta.json")


def canonical_json(obj: object) -> str:
    """Deterministic JSON: sorted keys, no spaces, tuples as lists, paths as POSIX strings.

    Note ``16`` and ``16.0`` differ: pass integers as integers.
    """
    return json.dumps(canon(obj), sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False)
