"""Validating USD files that carry measured materials: every UsdValidation validator plus
the project's rules.

Project rules, per prim: ``schema-registered`` (MeasuredBrdfAPI is known to USD),
``schema-applied`` (a Material with a usdBrdf surface output has the API),
``table-authored``, ``table-path`` (relative, no ``..``, no URL scheme),
``table-resolves`` (the file exists), ``table-inside-root`` (its real path, symlinks
followed, lies under the folder of the layer that authors it), ``table-header`` (the
file reads as a table; its provenance agrees with the schema's), ``preview-fallback``
(the universal surface is a UsdPreviewSurface), ``energy-conservation`` (a warning
when the table's directional albedo exceeds 1 + 0.02, :mod:`usd_brdf.table.energy`)
and ``provenance`` (where a table was resampled, the raw digest and sample name are there).

Before anything is composed, the layers are read from their files
(:func:`usd_brdf.usd.layers.walk`): ``root-layer`` (the root layer holds prims or
sublayers), ``default-prim`` (it names a defaultPrim; a material asset's is a
Material), and, when the file is a material asset (its root layer's defaultPrim is a
Material or applies the API), ``asset-inside-root`` checks every asset path of every
layer it names against the asset's folder: nothing outside it is opened (a path that escapes
stops there too: the validators could read it); other files get
``layer-stack`` (every layer they name is a readable regular file, no layer names itself
or closes a cycle). A layer that was not read, or a cycle, stops there: the stage is not
composed. A root layer that is missing, not a regular file, empty or unparsable is bad
input (exit 3). Composition errors come from UsdValidation's ``CompositionErrorTest``.
Findings are errors or warnings.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from . import SCHEMA_NAME, UsdError, open_stage
from .paths import asset_root, authored_problem, inside_asset


@dataclass(frozen=True)
class Finding:
    severity: str        # "error", "warning", or "note" (a check this USD build cannot make; no verdict)
    where: str           # a prim path, or the file
    rule: str
    message: str

    def line(self) -> str:
        return f"{self.severity}: {self.where}: {self.rule}: {self.message}"


@dataclass(frozen=True)
class Validation:
    """Every finding for one file; the verdict is ``fail`` with errors, ``warn`` with warnings."""

    path: Path
    findings: tuple[Finding, ...]

    @property
    def errors(self) -> int:
        return sum(f.severity == "error" for f in self.findings)

    @property
    def warnings(self) -> int:
        return sum(f.severity == "warning" for f in self.findings)

    @property
    def verdict(self) -> str:
        return "fail" if self.errors else ("warn" if self.warnings else "pass")

    def lines(self) -> list[str]:
        return [f.line() for f in self.findings]

    def summary(self) -> str:
        notes = len(self.findings) - self.errors - self.warnings
        return (f"{self.path}: {self.errors} error(s), {self.warnings} warning(s)"
                + (f", {notes} note(s) (checks this USD build cannot make)" if notes else ""))


def validate_file(path: str | os.PathLike) -> Validation:
    """:func:`validate`, as a stage result."""
    return Validation(Path(path), tuple(validate(path)))


def validate(path: str | os.PathLike) -> list[Finding]:
    """Every finding for the USD file at ``path``. Its layers are read from their files first
    (:func:`_layer_findings`); the stage is composed, with payloads loaded, only when every
    layer was read and none names a layer outside the asset or closes a cycle."""
    from pxr import Usd, UsdShade, UsdValidation

    path = Path(path)
    findings, safe = _layer_findings(path)
    if not safe:
        return findings
    stage = open_stage(path, composition_errors=False)      # those are CompositionErrorTest's findings
    findings += _usd_validation(stage, UsdValidation)
    if not Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(SCHEMA_NAME):
        findings.append(Finding("error", str(path), "schema-registered", f"{SCHEMA_NAME} is not registered"))
    for prim in stage.Traverse():
        findings += _model_hierarchy(prim)
        if prim.IsA(UsdShade.Material):
            findings += _material(prim, UsdShade) + _mdl(prim, UsdShade)
    return findings + _default_prim(stage, path)


def _layer_findings(path: Path) -> tuple[list[Finding], bool]:
    """The root layer's own findings (empty, no defaultPrim) and, for a material asset (its
    defaultPrim is a Material or has the API in the root layer), every asset path of every
    layer checked against the asset's folder (``asset-inside-root``); for other files, the
    layers they name read and checked for cycles (``layer-stack``). Also whether composing is
    safe. An unreadable root layer raises :class:`~usd_brdf.usd.UsdError`."""
    from .layers import read_layer, walk

    if not path.is_file() and not path.exists():
        raise UsdError(f"{path}: not found")
    layer = read_layer(path)
    findings = _root_findings(path, layer)
    if path.suffix == ".usdz":
        return findings, True
    asset = is_material_asset(layer)
    result = walk(path, [asset_root(path).resolve()] if asset else None, relative_only=asset)
    where = f"/{layer.defaultPrim}" if asset and layer.defaultPrim else str(path)
    rule = "asset-inside-root" if asset else "layer-stack"
    # A shot's missing files are UsdValidation's (composition errors, missing references) to report.
    problems = [p for p in result.problems if asset or p.kind != "missing"]
    findings += [Finding("error", where, rule, p.line()) for p in problems]
    escaped = asset and any(p.kind == "asset" for p in result.problems)     # nothing outside is opened
    return findings, not result.layer_problems and not escaped


def is_material_asset(layer) -> bool:
    """Whether a root layer (an Sdf layer, uncomposed) is a material asset's: its defaultPrim's
    spec is a Material or applies the schema, or a root prim spec applies the schema."""
    specs = list(layer.rootPrims)
    default = layer.GetPrimAtPath(f"/{layer.defaultPrim}") if layer.defaultPrim else None
    return bool(default and default.typeName == "Material") or any(_applies_api(s) for s in specs)


def _applies_api(spec) -> bool:
    schemas = spec.GetInfo("apiSchemas") if spec.HasInfo("apiSchemas") else None
    items = list(schemas.GetAddedOrExplicitItems()) if schemas is not None else []
    return SCHEMA_NAME in items


def _root_findings(path: Path, layer) -> list[Finding]:
    """``root-layer``: a root layer with no prims and no sublayers; one without defaultPrim,
    or whose defaultPrim names no root prim."""
    where = str(path)
    if not layer.rootPrims and not layer.subLayerPaths:
        return [Finding("error", where, "root-layer", "the root layer is empty: no prims and no sublayers")]
    if not layer.defaultPrim:
        return [Finding("error", where, "default-prim", "the root layer has no defaultPrim")]
    return []


def _default_prim(stage, path: Path) -> list[Finding]:
    """``default-prim``: the composed defaultPrim exists; in a material asset (measured
    materials in the stage) it is a Material."""
    from pxr import UsdShade

    if not stage.GetRootLayer().defaultPrim:
        return []                                       # reported from the root layer
    default = stage.GetDefaultPrim()
    if not default:
        return [Finding("error", str(path), "default-prim",
                        f"defaultPrim {stage.GetRootLayer().defaultPrim!r} names no prim")]
    measured = default.HasAPI(SCHEMA_NAME) or is_material_asset(stage.GetRootLayer())
    if measured and not default.IsA(UsdShade.Material):
        kind = default.GetTypeName() or "an untyped prim"
        return [Finding("error", str(default.GetPath()), "default-prim",
                        f"a material asset's defaultPrim must be a Material, found {kind}")]
    return []


#: USD's own diagnostics that are noise: Sdr names the node it parses from the measured shader's
#: ``info:usdBrdf:sourceAsset`` with a prim-path-invalid identifier and warns once a process.
USD_NOISE = re.compile(r"Invalid prim name '\d+<UsdBrdfMeasured><\w*>'")


@contextlib.contextmanager
def _without_usd_noise():
    """USD writes its warnings to file descriptor 2 itself, past ``sys.stderr``: capture them for the
    block and pass on every line but :data:`USD_NOISE`."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as captured:
        os.dup2(captured.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            captured.seek(0)
            for line in captured.read().decode("utf-8", "replace").splitlines(keepends=True):
                if not USD_NOISE.search(line):
                    sys.stderr.write(line)
            sys.stderr.flush()


def _usd_validation(stage, UsdValidation) -> list[Finding]:
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    out = []
    with _without_usd_noise():
        errors = list(UsdValidation.ValidationContext(validators).Validate(stage))
    for error in errors:
        kind = error.GetType()
        if kind not in (UsdValidation.ValidationErrorType.Error, UsdValidation.ValidationErrorType.Warn):
            continue
        sites = [str(s.GetPrim().GetPath()) for s in error.GetSites() if s.IsPrim()]
        where = sites[0] if sites else stage.GetRootLayer().identifier
        name = error.GetValidator().GetMetadata().name if error.GetValidator() else error.GetName()
        severity = "error" if kind == UsdValidation.ValidationErrorType.Error else "warning"
        message = " ".join(error.GetMessage().split())
        missing = _missing_sdr_plugin(error.GetName(), message)
        if missing:
            severity, message = "note", f"{message} ({missing})"
        out.append(Finding(severity, where, name, message))
    return out


#: Sdr plugins usd-core does not ship: the shaders they define cannot be looked up here.
_SDR_PLUGINS = {
    "mdl": ("sourceType 'mdl'", "this USD build has no Sdr parser for MDL (usd-core ships none; Omniverse's "
            "has one): the module is checked by the mdl-module rule instead"),
    "mtlx": ("shaderId 'ND_", "this USD build has no MaterialX Sdr plugin (usd-core ships none); publish "
             "validates the graph's .mtlx with MaterialX"),
}


def _missing_sdr_plugin(name: str, message: str) -> str | None:
    """Why a ShaderSdrCompliance finding is about this USD build, not the file: a shader of
    an Sdr plugin (MDL, MaterialX) that is not installed. None for any other finding, or
    when the plugin is there (then the finding stands)."""
    from pxr import Sdr

    if name not in ("MissingSourceTypeInRegistry", "MissingShaderIdInRegistry"):
        return None
    registry = Sdr.Registry()
    for source_type, (marker, why) in _SDR_PLUGINS.items():
        if marker in message and source_type not in registry.GetAllShaderNodeSourceTypes():
            if source_type == "mtlx" and any(i.startswith("ND_") for i in registry.GetShaderNodeIdentifiers()):
                return None
            return why
    return None


def _model_hierarchy(prim) -> list[Finding]:
    """``model-hierarchy``: a prim with a kind is a model (``IsModel()``), i.e. every ancestor
    is a group-kinded model (group, assembly), so model traversals reach it."""
    from pxr import Usd

    kind = Usd.ModelAPI(prim).GetKind()
    if not kind or prim.IsModel() or kind == "subcomponent":
        return []
    parent = prim.GetParent()
    while parent and not parent.IsPseudoRoot() and parent.IsGroup():
        parent = parent.GetParent()
    return [Finding("warning", str(prim.GetPath()), "model-hierarchy",
                    f"kind {kind!r}, but not a model: {parent.GetPath()} is not a group-kinded model (kind "
                    f"{Usd.ModelAPI(parent).GetKind() or 'none'!r}); model traversals stop there")]


def _mdl(prim, UsdShade) -> list[Finding]:
    """``mdl-module``: the module an ``mdl`` surface names resolves, and its text is sound at the
    syntax level (:func:`usd_brdf.usd.mdl.check_module`: version, ``::df`` imported, the
    sub-identifier exported, every resource relative and resolving). MDL is not compiled here."""
    from .mdl import check_module

    output = UsdShade.Material(prim).GetSurfaceOutput("mdl")
    sources = output.GetConnectedSources()[0] if output else []
    if not sources:
        return []
    shader = UsdShade.Shader(sources[0].source.GetPrim())
    asset = shader.GetSourceAsset("mdl") if shader.GetImplementationSource() == "sourceAsset" else None
    where = str(shader.GetPath())
    if not asset or not asset.path:
        return [Finding("error", where, "mdl-module", "the mdl surface has no info:mdl:sourceAsset")]
    if not asset.resolvedPath or not Path(asset.resolvedPath).is_file():
        return [Finding("error", where, "mdl-module", f"@{asset.path}@ does not resolve to a file")]
    check = check_module(asset.resolvedPath, shader.GetSourceAssetSubIdentifier("mdl") or None)
    return [Finding("error", where, "mdl-module", problem) for problem in check.problems]


def _material(prim, UsdShade) -> list[Finding]:
    where = str(prim.GetPath())
    material = UsdShade.Material(prim)
    has_output = bool(material.GetSurfaceOutput("usdBrdf"))
    if not prim.HasAPI(SCHEMA_NAME):
        if has_output:
            return [Finding("error", where, "schema-applied", f"has outputs:usdBrdf:surface but not {SCHEMA_NAME}")]
        return []
    out = _table(prim, where)
    preview, _, _ = material.ComputeSurfaceSource("")
    if not preview or UsdShade.Shader(preview.GetPrim()).GetIdAttr().Get() != "UsdPreviewSurface":
        out.append(Finding("error", where, "preview-fallback", "the universal surface is not a UsdPreviewSurface"))
    method = prim.GetAttribute("usdBrdf:provenance:resampleMethod").Get()
    if method in ("nurbs", "scattered"):
        for attr in ("rawDigest", "sampleName"):
            if not prim.GetAttribute(f"usdBrdf:provenance:{attr}").Get():
                out.append(Finding("warning", where, "provenance", f"usdBrdf:provenance:{attr} is empty for a "
                                                                  f"{method} table"))
    return out


def _table(prim, where: str) -> list[Finding]:
    attr = prim.GetAttribute("inputs:usdBrdf:table")
    value = attr.Get() if attr.HasAuthoredValue() else None
    if value is None or not value.path:
        return [Finding("error", where, "table-authored", "inputs:usdBrdf:table has no value")]
    authored = value.path
    layer = attr.GetPropertyStack()[0].layer
    if authored_problem(authored) or (".." in Path(authored).parts and not _stays_inside(authored, layer)):
        return [Finding("error", where, "table-path", f"@{authored}@ must be relative and stay inside the asset "
                                                      "(no '..' out of it, no absolute path or URL)")]
    from pxr import Ar

    if value.resolvedPath and Ar.IsPackageRelativePath(value.resolvedPath):
        return _packaged(prim, where, authored, value.resolvedPath)
    if not value.resolvedPath or not Path(value.resolvedPath).is_file():
        return [Finding("error", where, "table-resolves", f"@{authored}@ does not resolve to a file")]
    root = asset_root(layer.realPath).resolve()
    real = Path(value.resolvedPath).resolve()
    if not real.is_relative_to(root):
        return [Finding("error", where, "table-inside-root", f"@{authored}@ resolves to {real}, outside {root}")]
    return _header(prim, where, real)


def _stays_inside(authored: str, layer) -> bool:
    """Whether a relative path with ``..`` stays inside the asset: the asset root of the layer
    that authors it (:func:`usd_brdf.usd.paths.asset_root`), or, in a usdz, the package."""
    import posixpath

    from pxr import Ar

    if Ar.IsPackageRelativePath(layer.identifier):
        inner = Ar.SplitPackageRelativePathInner(layer.identifier)[1]
        norm = posixpath.normpath(posixpath.join(posixpath.dirname(inner), authored))
        return norm != ".." and not norm.startswith("../")
    return bool(layer.realPath) and inside_asset(authored, layer.realPath)


def _packaged(prim, where: str, authored: str, resolved: str) -> list[Finding]:
    """A table inside a usdz package: it must open through Ar; its header is read from a copy."""
    import tempfile

    from pxr import Ar

    asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
    if asset is None:
        return [Finding("error", where, "table-resolves", f"@{authored}@ is not in the package")]
    data = asset.GetBuffer()
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / Path(authored).name
        copy.write_bytes(bytes(data))
        return _header(prim, where, copy)


def _header(prim, where: str, path: Path) -> list[Finding]:
    from ..errors import UsdBrdfError
    from ..table.formats import read_table

    try:
        table = read_table(path)
    except UsdBrdfError as exc:
        return [Finding("error", where, "table-header", str(exc))]
    from ..table.energy import TOLERANCE, check_energy

    out = []
    method = prim.GetAttribute("usdBrdf:provenance:resampleMethod").Get()
    recorded = table.provenance.get("resample", {}).get("method")
    if recorded and method != recorded:
        out.append(Finding("warning", where, "table-header", f"the table was made by {recorded}, the material says "
                                                             f"{method}"))
    energy = check_energy(table)
    if energy.gains:
        out.append(Finding("warning", where, "energy-conservation",
                           f"{path.name}: directional albedo reaches {energy.worst:.3f} (above 1 + {TOLERANCE:g}) "
                           f"at {energy.where()}"))
    return out
