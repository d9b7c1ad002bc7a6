"""A robot's visual meshes (what it looks like) read from its URDF's mesh files and cached on disk.

A URDF's ``<visual>`` meshes are often COLLADA (``.dae``, HyQ's), which MuJoCo cannot read. They are
converted here with trimesh (its COLLADA reader uses pycollada) into parts MuJoCo takes as mesh vertices and
faces (``MjSpec.add_mesh(uservert=..., userface=...)``), one part per geometry of the file with the file's
scene transforms and the URDF's ``scale`` applied and the file's own colour (:class:`MeshPart`).

The conversion runs once per mesh file: its result is kept under :func:`cache_dir` (``QUADCRAWL_CACHE_DIR``,
else ``$XDG_CACHE_HOME/quadcrawl``, else ``~/.cache/quadcrawl``; then ``meshes/``) in a ``.npz`` named after
the file content's SHA-256, the scale and :data:`CONVERTER_VERSION`, so an edited mesh is converted again and
a cached one is read back (a few milliseconds) without trimesh. Within a process each file is read once.
Formats MuJoCo reads itself are converted the same way (one code path; trimesh reads STL and OBJ too).
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadcrawl.errors import ConfigError

__all__ = ["CONVERTER_VERSION", "MeshPart", "cache_dir", "load_visual_mesh"]

log = logging.getLogger(__name__)

CONVERTER_VERSION = 1  # bump when the conversion changes: older cache entries are then ignored


@dataclass(frozen=True)
class MeshPart:
    """One geometry of a mesh file: vertices (n, 3) [m] in the file's frame (scaled), triangles (m, 3)
    (vertex indices), and the file's colour for it, rgba (4,) in [0, 1], or None where the file has none."""

    vertices: np.ndarray
    faces: np.ndarray
    rgba: tuple[float, float, float, float] | None


def cache_dir() -> Path:
    """The folder of converted meshes: ``QUADCRAWL_CACHE_DIR``, else ``$XDG_CACHE_HOME/quadcrawl``, else
    ``~/.cache/quadcrawl``; then ``meshes``."""
    root = os.environ.get("QUADCRAWL_CACHE_DIR")
    if not root:
        xdg = os.environ.get("XDG_CACHE_HOME")
        root = str(Path(xdg) / "quadcrawl") if xdg else str(Path.home() / ".cache" / "quadcrawl")
    return Path(root) / "meshes"


def load_visual_mesh(path: Path, scale: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> tuple[MeshPart, ...]:
    """The parts of the mesh file at ``path`` scaled by ``scale`` (3,): from the cache, else converted (and
    cached). Raises ConfigError when the file cannot be read as a mesh or trimesh is missing."""
    path = Path(path).resolve()
    st = path.stat()
    return _load(str(path), st.st_mtime_ns, st.st_size, tuple(float(s) for s in scale))


@functools.lru_cache(maxsize=256)
def _load(path: str, mtime_ns: int, size: int, scale: tuple[float, float, float]) -> tuple[MeshPart, ...]:
    """Memoised per file version (path, modification time, size) and scale."""
    del mtime_ns, size  # the memo's key only
    data = Path(path).read_bytes()
    digest = hashlib.sha256(data).hexdigest()[:24]
    scale_key = "x".join(f"{s:g}" for s in scale)
    cached = cache_dir() / f"{Path(path).stem}-{digest}-s{scale_key}-v{CONVERTER_VERSION}.npz"
    if cached.is_file():
        try:
            return _read(cached)
        except (OSError, ValueError, KeyError) as exc:  # a damaged entry: convert again
            log.warning("mesh cache %s unreadable (%s); converting %s again", cached, exc, path)
    parts = _convert(Path(path), scale)
    _write(cached, parts)
    return parts


def _convert(path: Path, scale: tuple[float, float, float]) -> tuple[MeshPart, ...]:
    try:
        import trimesh
    except ImportError as exc:  # a base dependency: only a broken install gets here
        raise ConfigError(f"visual mesh {path}: trimesh is not installed (pip install trimesh pycollada)") from exc
    try:
        loaded = trimesh.load(str(path), force="scene", process=False)
    except Exception as exc:  # trimesh's readers raise many kinds (ValueError, KeyError, XML errors, ...)
        raise ConfigError(f"visual mesh {path}: not readable as a mesh ({type(exc).__name__}: {exc})") from exc
    parts = []
    for mesh in loaded.dump():  # one mesh per geometry instance, the scene graph's transforms applied
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            continue  # points and lines (a COLLADA scene's helpers) have nothing to draw
        vertices = np.asarray(mesh.vertices, dtype=float) * np.asarray(scale)
        parts.append(MeshPart(vertices, np.asarray(mesh.faces, dtype=np.int32), _colour(mesh)))
    if not parts:
        raise ConfigError(f"visual mesh {path}: no triangles in it")
    return tuple(parts)


def _colour(mesh) -> tuple[float, float, float, float] | None:
    """The part's own colour: its material's base (PBR) or diffuse colour, or its face / vertex colours'
    main one; None where it has none."""
    visual = mesh.visual
    if visual is None or visual.kind is None:
        return None
    material = getattr(visual, "material", None)
    if material is not None:
        base = getattr(material, "baseColorFactor", None)
        colour = getattr(material, "diffuse", None) if base is None else base
    else:
        colour = visual.main_color
    if colour is None:
        return None
    c = np.asarray(colour).ravel()
    rgba = c / 255.0 if c.dtype.kind in "ui" else c.astype(float)  # trimesh's colours are uint8
    rgba = np.concatenate([rgba[:4], np.ones(4 - len(rgba[:4]))])
    return tuple(float(v) for v in rgba)  # type: ignore[return-value]


def _read(path: Path) -> tuple[MeshPart, ...]:
    with np.load(path) as z:
        n = int(z["n_parts"])
        return tuple(
            MeshPart(
                z[f"vertices_{i}"],
                z[f"faces_{i}"],
                None if np.isnan(z[f"rgba_{i}"]).any() else tuple(float(c) for c in z[f"rgba_{i}"]),
            )
            for i in range(n)
        )


def _write(path: Path, parts: tuple[MeshPart, ...]) -> None:
    """Write the parts to ``path`` (atomically: a parallel run reads a whole file or none); a cache that
    cannot be written is skipped with a warning (the mesh is converted again next time)."""
    arrays: dict[str, np.ndarray] = {"n_parts": np.array(len(parts))}
    for i, p in enumerate(parts):
        arrays[f"vertices_{i}"] = p.vertices
        arrays[f"faces_{i}"] = p.faces
        arrays[f"rgba_{i}"] = np.array(p.rgba if p.rgba is not None else [np.nan] * 4, dtype=float)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, **arrays)
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would keep a shared cache to its writer
        os.replace(tmp, path)
    except OSError as exc:
        log.warning("mesh cache %s not written (%s): the mesh is converted again next run", path, exc)
