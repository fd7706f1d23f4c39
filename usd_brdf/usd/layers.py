"""A layer stack read from its files, before anything is composed.

:func:`walk` reads a root layer and, recursively, every layer it names (sublayers,
references, payloads, value clips: any asset path whose extension is a USD layer
format), each through :func:`read_layer`: a regular, non-empty file of at most
:data:`MAX_LAYER_BYTES`, parsed by Sdf into an anonymous layer (text layers from the
bytes read; crate layers after :func:`usd_brdf.usd.crate.check_crate` bounded their
arrays). Nothing is composed, nothing is resolved through a search path, and no file is
opened before its path was checked:

* with ``roots`` (a material asset's folder, or render's ``--confine`` folders), a path
  whose normalised location, then whose real location (symlinks followed), lies outside
  every root is a problem, never opened; ``relative_only`` also refuses absolute paths
  (a material asset must be movable); URLs and expression paths are refused;
* a path that does not exist, or is not a regular file (a FIFO, a folder, a device);
* a layer that names itself, or a cycle of layers (``a -> b -> a``);
* more than :data:`MAX_DEPTH` nested layers or :data:`MAX_LAYERS` layers in all.

Each problem names the layer that authors the path and the path. The root itself must
be readable: its failure raises ``error``.
"""

from __future__ import annotations

import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path

from ..readers import file_kind, open_regular, read_regular_text
from . import UsdError, register, tf_error_message

#: An asset path that is a URL (``file:``, ``http:``...).
URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")
#: Largest layer file read (text or crate): 256 MiB.
MAX_LAYER_BYTES = 1 << 28
#: Deepest chain of layers naming layers (root = 1).
MAX_DEPTH = 32
#: Most layers in one walk.
MAX_LAYERS = 1000
#: Layer formats read as crate (binary) when their first bytes say so.
CRATE_MAGIC = b"PXR-USDC"
MISSING = "does not resolve to a file"


@dataclass(frozen=True)
class Problem:
    """One asset path that cannot be followed: ``layer`` authors ``authored``."""

    layer: Path
    authored: str
    message: str
    kind: str = "asset"          # "asset" (a file refused), "missing" (a file not there), "layer" (a layer
    #                              that was not read), "cycle" (a layer naming itself or closing a cycle)

    def line(self) -> str:
        return f"{self.layer}: @{self.authored}@ {self.message}"


@dataclass
class Walk:
    """Every layer (real paths, root first), every other file named, and the problems found."""

    root: Path
    layers: list[Path] = field(default_factory=list)
    assets: list[Path] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)
    root_layer: object = None    # the root's anonymous Sdf layer

    @property
    def layer_problems(self) -> list[Problem]:
        """Problems that make composing unsafe (a layer not read, a cycle)."""
        return [p for p in self.problems if p.kind in ("layer", "cycle")]

    def require_clean(self, error: type[Exception] = UsdError) -> None:
        """Raise ``error`` with the first problem (and how many more) if there is any."""
        if self.problems:
            more = f" (and {len(self.problems) - 1} more)" if len(self.problems) > 1 else ""
            raise error(self.problems[0].line() + more)


def is_layer_path(path: str | os.PathLike) -> bool:
    """Whether ``path``'s extension is a USD layer format other than a usdz package."""
    from pxr import Sdf

    ext = Path(path).suffix.lstrip(".")
    return bool(ext) and ext != "usdz" and Sdf.FileFormat.FindByExtension(ext) is not None


def read_layer(path: str | os.PathLike, what: str = "USD layer", error: type[Exception] = UsdError,
               max_elements: int | None = None):
    """``path`` as an anonymous Sdf layer, nothing it names opened. Checked: a regular file
    (a FIFO never blocks), not empty, at most :data:`MAX_LAYER_BYTES`; crate arrays at most
    ``max_elements`` long; a parse error is ``error`` naming ``path:line:col``."""
    register()
    from pxr import Sdf, Tf

    path = Path(path)
    with open_regular(path, what, error, MAX_LAYER_BYTES) as f:
        size, head = os.fstat(f.fileno()).st_size, f.read(len(CRATE_MAGIC))
    if size == 0:
        raise error(f"{path}: {what} is empty (0 bytes), not a USD layer")
    try:
        if head == CRATE_MAGIC or path.suffix in (".usdc", ".usdz"):
            if head == CRATE_MAGIC or head[:2] == b"PK":
                from .crate import check_crate

                check_crate(path, max_elements, error)
            layer = Sdf.Layer.OpenAsAnonymous(str(path))
        else:
            text = read_regular_text(path, what, error, MAX_LAYER_BYTES)
            layer = Sdf.Layer.CreateAnonymous(path.stem + ".usda")
            layer.ImportFromString(text)
    except Tf.ErrorException as exc:
        message = tf_error_message(exc)
        raise error(f"{path}{'' if message.startswith(':') else ': '}{message}") from None
    if layer is None:
        raise error(f"{path}: {what} cannot be read as a USD layer")
    return layer


def authored_asset_paths(layer) -> list[str]:
    """Every asset path authored in ``layer`` (sublayers, arcs, clips, attribute values), in order."""
    from pxr import UsdUtils

    found: list[str] = []

    def collect(asset_path: str) -> str:
        if asset_path:
            found.append(asset_path)
        return asset_path

    UsdUtils.ModifyAssetPaths(layer, collect)
    return found


def arc_asset_paths(layer) -> set[str]:
    """The asset paths of ``layer``'s composition arcs: sublayers, references and payloads
    (in variants too; deleted list items excluded)."""
    from pxr import Sdf

    found = set(layer.subLayerPaths)

    def visit(path) -> None:
        if not (path.IsPrimPath() or path.IsPrimVariantSelectionPath()):
            return
        spec = layer.GetPrimAtPath(path)
        if spec is None:
            return
        for arcs in (spec.referenceList, spec.payloadList):
            for item in (*arcs.explicitItems, *arcs.prependedItems, *arcs.appendedItems, *arcs.addedItems):
                if item.assetPath:
                    found.add(item.assetPath)

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    return found


class _Walker:
    def __init__(self, roots, relative_only: bool, max_elements: int | None, root_word: str):
        self.roots = [(Path(os.path.abspath(r)), Path(r).resolve()) for r in roots] if roots is not None else None
        self.relative_only, self.max_elements, self.root_word = relative_only, max_elements, root_word
        self.seen: set[Path] = set()

    def inside(self, path: Path, real: bool) -> bool:
        return any(path.is_relative_to(r[1] if real else r[0]) or path.is_relative_to(r[1]) for r in self.roots)

    def where(self) -> str:
        return " ".join(str(r[1]) for r in self.roots)

    def check(self, layer_path: Path, authored: str) -> tuple[Path | None, str | None]:
        """(the file's location, None), or (None, why it is not followed); nothing is opened."""
        if authored.startswith("`"):
            return None, "is an expression; asset paths here must be plain file paths"
        if URL.match(authored):
            return None, f"is a URL; asset paths must be relative to the {self.root_word}"
        outer = authored.split("[", 1)[0] if authored.endswith("]") else authored   # a file inside a package
        if os.path.isabs(outer) and self.relative_only:
            return None, f"is absolute; asset paths must be relative to the {self.root_word}"
        anchored = Path(os.path.normpath(os.path.join(layer_path.parent, outer)))
        if self.roots is not None and not self.inside(anchored, real=False):
            return None, f"climbs out of the {self.root_word} {self.where()}"
        try:
            st = os.stat(anchored)
        except OSError:
            return None, MISSING
        real = anchored.resolve()
        if self.roots is not None and not self.inside(real, real=True):
            return None, f"resolves to {real} (symlinks followed), outside the {self.root_word} {self.where()}"
        if not stat.S_ISREG(st.st_mode):
            return None, f"is {file_kind(st.st_mode)}, not a regular file"
        if st.st_size == 0:
            return None, "is an empty file (0 bytes)"
        return anchored, None


def walk(root: str | os.PathLike, roots: list | None = None, relative_only: bool = False,
         error: type[Exception] = UsdError, max_elements: int | None = None, root_word: str = "asset root",
         max_layers: int = MAX_LAYERS, max_depth: int = MAX_DEPTH) -> Walk:
    """Read ``root`` and every layer it names (see the module docstring); ``roots`` None checks
    files, cycles and bounds but not containment. The root's own failure raises ``error``."""
    root = Path(os.path.abspath(root))
    walker = _Walker(roots, relative_only, max_elements, root_word)
    if walker.roots is not None and not (walker.inside(root, False) and walker.inside(root.resolve(), True)):
        raise error(f"{root}: outside the {root_word} {walker.where()}")
    result = Walk(root)
    result.root_layer = read_layer(root, error=error, max_elements=max_elements)
    _visit(result, walker, root, result.root_layer, [root.resolve()], error, max_layers, max_depth)
    return result


def _visit(result: Walk, walker: _Walker, path: Path, layer, chain: list[Path], error, max_layers: int,
           max_depth: int) -> None:
    """Check every asset path ``layer`` (read from ``path``) authors; read and visit the layers among them."""
    result.layers.append(chain[-1])
    walker.seen.add(chain[-1])
    arcs = arc_asset_paths(layer)
    for authored in authored_asset_paths(layer):
        target, why = walker.check(path, authored)
        outer = authored.split("[", 1)[0]
        is_layer = is_layer_path(outer)
        kind = "layer" if is_layer or outer.lower().endswith(".usdz") else "asset"
        if why is None and not is_layer:
            result.assets.append(target.resolve())
            why = _package(target, walker, error)
        elif why is None:
            why, kind = _follow(result, walker, target, chain, error, max_layers, max_depth)
            if kind == "cycle" and authored not in arcs:
                why = None          # assetInfo identifier, a clip: names a layer, composes nothing
        if why is not None:
            missing = kind != "cycle" and why == MISSING
            result.problems.append(Problem(path, authored, why, "missing" if missing and kind == "asset" else kind))


def _package(target: Path, walker: _Walker, error) -> str | None:
    """A usdz package is read as a layer (its crate arrays bounded), not walked: its paths are
    package-relative. Why it cannot be used, or None."""
    if target.suffix.lower() != ".usdz":
        return None
    try:
        read_layer(target, "usdz package", error, walker.max_elements)
    except error as exc:
        return f"cannot be read: {exc}"
    return None


def _follow(result: Walk, walker: _Walker, target: Path, chain: list[Path], error, max_layers: int,
            max_depth: int) -> tuple[str | None, str]:
    """Read and visit the layer ``target``: (None, "layer"), or (why it was not, the problem's kind)."""
    real = target.resolve()
    if real == chain[-1]:
        return "names the layer itself (a self-reference)", "cycle"
    if real in chain:
        loop = " -> ".join(p.name for p in chain[chain.index(real):] + [real])
        return f"makes a cycle of layers ({loop})", "cycle"
    if real in walker.seen:
        return None, "layer"
    if len(chain) >= max_depth:
        return f"is nested {len(chain) + 1} layers deep, more than the limit of {max_depth}", "layer"
    if len(walker.seen) >= max_layers:
        return f"is one layer more than the limit of {max_layers}", "layer"
    try:
        layer = read_layer(target, error=error, max_elements=walker.max_elements)
    except error as exc:
        return f"cannot be read: {exc}", "layer"
    _visit(result, walker, target, layer, chain + [real], error, max_layers, max_depth)
    return None, "layer"
