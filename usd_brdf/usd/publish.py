"""Publishing a BRDF table as a versioned USD material asset.

Layout (``OUT/NAME`` is the asset root; nothing is ever written outside it)::

    NAME/NAME.usda                     root layer: defaultPrim /NAME, kind component, assetInfo
                                       {name, identifier}, variant set "version" (each variant
                                       authors assetInfo.version and references its layer)
    NAME/NAME.usdz                     (--usdz) the root layer packaged, every version in it
    NAME/shaders/UsdBrdfMeasured.usda  the measured shader's Sdr definition (its source asset)
    NAME/tables/<sha256[:16]>.<ext>    tables, stored once by content (:mod:`.store`): the full
                                       table, its coarse preview, its .mbsdf export
    NAME/v001/NAME.usda                the version's layer: the Material and its shaders
    NAME/v001/NAME_table.usda          its payload: the full table on the Material's interface
    NAME/v001/NAME.mdl                 (isotropic tables) the MDL module of the mdl context

Versions live side by side in versioned folders, and the root layer's ``version``
variant set selects one (the newest by default), so a shot that references the root
layer can switch versions without re-authoring anything; ``assetInfo.version`` is
authored inside each variant, so it follows the selection. The Material has
MeasuredBrdfAPI applied and filled: ``outputs:usdBrdf:surface`` drives the
UsdBrdfMeasured shader, declared by its source asset (the asset's copy of its
definition, so any USD process knows it without a plugin), whose inputs connect to the
Material's interface inputs (one source of truth); ``outputs:surface`` drives a
UsdPreviewSurface fitted to the table (:func:`usd_brdf.models.preview.fit_preview`),
its fit error recorded on the Material; ``outputs:mdl:surface`` (isotropic tables) an MDL
``df::measured_bsdf`` (:mod:`.mdl`).

The full table is a payload: the Material's ``inputs:usdBrdf:table`` is authored in the
payload layer, and the measured shader's own ``inputs:table`` holds a coarse preview
(at most :data:`PREVIEW_NODES` nodes per axis). A stage opened with payloads unloaded
(layout) resolves only the preview; loaded (the renderer's default), the interface's
full table wins through the connection.

Publishing input identical to the newest version (the same table bytes and the same
authored files) writes nothing and says so, unless ``force``. A version folder appears
whole or not at all (built beside its final place, then swapped in by one rename,
:func:`usd_brdf.atomic.replace_dir`); stored tables are written atomically before it and
the root layer atomically after it, so after a kill at any point the root layer names
only versions whose folders and tables are whole. The asset folder is never a symlink:
publish refuses to write through one.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..atomic import replace_dir, staging_dir, write_bytes_atomic
from . import SHADER_ID, SOURCE_TYPE, UsdError, register, set_stage_metrics, shader_definition
from .paths import require_contained
from .store import FOLDER, derived_name, file_digest, stored_name

VERSION_RE = re.compile(r"^v(\d{3,})$")
#: Most nodes per axis of the preview table (a layout stage's table).
PREVIEW_NODES = 8
#: Files of a version folder that are bookkeeping, not content (atomic.staging_dir's marker).
_BOOKKEEPING = (".usd-brdf-output",)


@dataclass(frozen=True)
class Published:
    root_layer: Path
    version_layer: Path
    version: int
    preview_fit_error: float
    usdz: Path | None
    energy: object = None        # usd_brdf.table.energy.EnergyCheck of the table
    unchanged: bool = False      # the input was identical to this (existing) version: nothing written
    openpbr_fit_error: float | None = None   # the OpenPBR Surface fit's (the mtlx context; usd_brdf.usd.mtlx)

    def warnings(self, table: str) -> list[str]:
        """The energy-gain warning, if the table gains energy (publish never changes the table)."""
        if not (self.energy is not None and self.energy.gains):
            return []
        return [self.energy.warning(table).replace("`--energy clamp`", "`usd-brdf table convert --energy clamp`")]

    def summary(self) -> str:
        if self.unchanged:
            return (f"unchanged: the table and everything publish would author are identical to version "
                    f"v{self.version:03d} ({self.version_layer}); nothing written (pass --force to publish "
                    f"a new version anyway)")
        return (f"wrote {self.root_layer} (version v{self.version:03d}: {self.version_layer}"
                + (f", {self.usdz}" if self.usdz else "") + f"); preview fit error {self.preview_fit_error:.1%}"
                + (f", OpenPBR fit error {self.openpbr_fit_error:.1%}" if self.openpbr_fit_error is not None else ""))


@dataclass(frozen=True)
class _Stored:
    """A file to store by content in the asset's tables folder: its source (a file whose
    bytes are stored) and its name there."""

    source: Path
    name: str
    derived: bool = False        # named by the source table's digest (:func:`.store.store_derived`)

    def asset_path(self) -> str:
        """The path a version layer (in ``vNNN/``) authors for it."""
        return f"../{FOLDER}/{self.name}"


def publish(table_path: str | os.PathLike, name: str, out_dir: str | os.PathLike, version: int | None = None,
            usdz: bool = False, force: bool = False) -> Published:
    """Publish ``table_path`` as version ``version`` (default: the next) of asset ``name`` under ``out_dir``."""
    register()
    from pxr import Sdf

    from ..models.openpbr_fit import fit_openpbr
    from ..models.preview import fit_preview
    from ..table.energy import check_energy
    from ..table.formats import read_table

    table_path = Path(table_path)
    if not Sdf.Path.IsValidIdentifier(name):
        raise UsdError(f"--name: expected a USD identifier (letters, digits, _; not starting with a digit), "
                       f"found {name!r}")
    table = read_table(table_path)
    if len(table.channels) != 3:
        raise UsdError(f"{table_path}: channels expected R, G, B for the preview fit, found {list(table.channels)}")
    root = Path(out_dir) / name
    if root.is_symlink() or (root.exists() and not root.is_dir()):
        raise UsdError(f"{root}: the asset folder is {'a symlink' if root.is_symlink() else 'a file'}; "
                       f"refusing to write through it")
    existing = existing_versions(root)
    version = version if version is not None else (max(existing) + 1 if existing else 1)
    if version < 1:
        raise UsdError(f"--version: expected >= 1, found {version}")
    tag = f"v{version:03d}"
    if version in existing and not force:
        raise UsdError(f"{root / tag}: version {version} of {name} exists; pass --force to replace it")
    fit = fit_preview(table.eval)
    openpbr = fit_openpbr(table.eval)
    with tempfile.TemporaryDirectory(prefix="usd-brdf-publish-") as tmp:
        stored = _derived_tables(table_path, table, Path(tmp))
        files = version_files(name, table, fit, stored, openpbr)
        newest = max(existing) if existing else None
        if newest is not None and not force and same_content(root / f"v{newest:03d}", files, root, stored):
            return Published(root / f"{name}.usda", root / f"v{newest:03d}" / f"{name}.usda", newest, fit.error,
                             None, check_energy(table), unchanged=True, openpbr_fit_error=openpbr.error)
        _write_version(root, tag, name, files, stored)
    versions = sorted(set(existing) | {version})
    root_layer = root / f"{name}.usda"
    write_bytes_atomic(root_layer, root_layer_text(name, versions, max(versions)).encode())
    if usdz:
        package(root_layer, root / f"{name}.usdz")
    return Published(root_layer, root / tag / f"{name}.usda", version, fit.error,
                     root / f"{name}.usdz" if usdz else None, check_energy(table), openpbr_fit_error=openpbr.error)


def _derived_tables(table_path: Path, table, tmp: Path) -> dict[str, _Stored]:
    """The files stored by content: ``table`` (the source's bytes), ``preview`` (a coarse
    table, or the table itself when it is small) and, for an isotropic table, ``mbsdf``
    (its MDL export); the derived ones are written in ``tmp`` first."""
    from ..table.formats import write_table
    from .mdl import ISOTROPIC

    digest = file_digest(table_path)
    full = _Stored(table_path, stored_name(digest, table_suffix(table_path)))
    out = {"table": full, "preview": full}
    coarse = preview_table(table)
    if coarse is not None:
        path = tmp / "preview.exr"
        write_table(coarse, path)
        out["preview"] = _Stored(path, derived_name(digest, "preview", ".exr"), derived=True)
    if table.parameterization in ISOTROPIC:
        path = tmp / "table.mbsdf"
        write_table(table, path)
        out["mbsdf"] = _Stored(path, derived_name(digest, "", ".mbsdf"), derived=True)
    return out


def preview_table(table):
    """The table resampled onto at most :data:`PREVIEW_NODES` regular nodes per axis (same
    parameterization), or None when it is no larger than that already."""
    from ..table.brdf_table import regular_axes

    shape = tuple(min(n, PREVIEW_NODES) for n in table.shape)
    if shape == tuple(table.shape):
        return None
    coarse = table.resampled(table.parameterization, regular_axes(table.parameterization, shape))
    provenance = dict(coarse.provenance)
    provenance["preview"] = {"of_shape": list(table.shape), "nodes_per_axis": PREVIEW_NODES}
    return coarse.replace(provenance=provenance)


def version_files(name: str, table, fit, stored: dict[str, _Stored], openpbr=None) -> dict[str, bytes]:
    """Every file of a version folder, by name: the version layer, its table payload,
    the OpenPBR fit's ``.mtlx`` (with ``openpbr``, :mod:`usd_brdf.usd.mtlx`) and the MDL
    module: for an isotropic table, ``df::measured_bsdf`` on its ``.mbsdf``; for an
    anisotropic one (with ``openpbr``), MaterialX's MDL of the OpenPBR graph."""
    from .mdl import MEASURED_PARAMETERS, materialx_module, mdl_identifier, module_text
    from .mtlx import mtlx_text

    files = {f"{name}_table.usda": payload_layer_text(name, stored["table"].asset_path()).encode()}
    mdl = None
    if "mbsdf" in stored:
        material = mdl_identifier(name)
        module = f"{material}.mdl"
        files[module] = module_text(material, stored["mbsdf"].asset_path(),
                                    f"the measured table {stored['table'].name}").encode()
        mdl = (f"./{module}", material, MEASURED_PARAMETERS)
    if openpbr is not None:
        files[f"{name}.mtlx"] = mtlx_text(name, openpbr.surface).encode()
        if mdl is None:         # anisotropic: the OpenPBR graph's MDL, from MaterialX's generator
            text, material, params = materialx_module(files[f"{name}.mtlx"].decode(), name,
                                                      f"the OpenPBR fit of the measured table {stored['table'].name}")
            files[f"{name}.mdl"] = text.encode()
            mdl = (f"./{name}.mdl", material, params)
    text = version_layer_text(name, stored["table"].asset_path(), table, fit,
                              preview_asset=stored["preview"].asset_path(), payload=f"./{name}_table.usda", mdl=mdl,
                              openpbr=openpbr)
    files[f"{name}.usda"] = text.encode()
    return files


def same_content(folder: Path, files: dict[str, bytes], root: Path, stored: dict[str, _Stored]) -> bool:
    """Whether the version ``folder`` holds exactly ``files`` (bookkeeping aside) and every
    stored table it would name is in place with its bytes."""
    if not folder.is_dir():
        return False
    present = {p.name for p in folder.iterdir() if p.name not in _BOOKKEEPING}
    if present != set(files):
        return False
    if any((folder / n).read_bytes() != data for n, data in files.items()):
        return False
    return all((root / FOLDER / s.name).is_file() for s in stored.values()) and _definition_current(root)


def _definition_current(root: Path) -> bool:
    copy = root / "shaders" / shader_definition().name
    return copy.is_file() and copy.read_bytes() == shader_definition().read_bytes()


def _write_version(root: Path, tag: str, name: str, files: dict[str, bytes], stored: dict[str, _Stored]) -> None:
    """Store the tables and the shader definition, then build the version folder beside its
    place, check it stays inside the asset, and swap it in."""
    from .store import store_derived, store_file

    root.mkdir(parents=True, exist_ok=True)
    for shared in (FOLDER, "shaders"):          # a planted link is replaced, never written through
        if (root / shared).is_symlink() or ((root / shared).exists() and not (root / shared).is_dir()):
            (root / shared).unlink()
        (root / shared).mkdir(exist_ok=True)
    for item in stored.values():
        if item.derived:
            store_derived(item.source, root, item.name)
        else:
            store_file(item.source, root)
    if not _definition_current(root):
        write_bytes_atomic(root / "shaders" / shader_definition().name, shader_definition().read_bytes())
    staging = staging_dir(root / tag)
    try:
        for file_name, data in files.items():
            write_bytes_atomic(staging / file_name, data)
        require_contained(staging / f"{name}.usda", root)
        replace_dir(staging, root / tag)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def existing_versions(root: Path) -> list[int]:
    """Version numbers of the ``vNNN`` folders under the asset root (staging folders start with a dot)."""
    if not root.is_dir():
        return []
    out = []
    for child in root.iterdir():
        m = VERSION_RE.match(child.name)
        if m and child.is_dir() and not child.is_symlink():
            out.append(int(m.group(1)))
    return sorted(out)


def payload_layer_text(name: str, table_asset: str) -> str:
    """The payload layer: the full table on the Material's ``inputs:usdBrdf:table``."""
    from pxr import Sdf

    layer = Sdf.Layer.CreateAnonymous(f"{name}_table.usda")
    set_stage_metrics(layer)
    prim = Sdf.PrimSpec(layer, name, Sdf.SpecifierOver)
    layer.defaultPrim = name
    attr = Sdf.AttributeSpec(prim, "inputs:usdBrdf:table", Sdf.ValueTypeNames.Asset)
    attr.default = Sdf.AssetPath(table_asset)
    return layer.ExportToString()


def version_layer_text(name: str, table_asset: str, table, fit, preview_asset: str | None = None,
                       payload: str | None = None, mdl: tuple | None = None, openpbr=None) -> str:
    """The version layer: the Material with MeasuredBrdfAPI, the measured shader, the preview
    fallback and, with ``mdl`` = (module path, material name, its parameters by Material
    input), the MDL surface.

    With ``payload`` (the payload layer's path), the interface's table is left to the payload
    and the measured shader's own ``inputs:table`` holds ``preview_asset``; without, the
    interface holds ``table_asset``.
    """
    from pxr import Gf, Sdf, Usd, UsdShade

    from .fallback import author_preview

    stage = Usd.Stage.CreateInMemory(f"{name}.usda", Usd.Stage.LoadNone)     # the payload is never opened
    set_stage_metrics(stage.GetRootLayer())
    material = UsdShade.Material.Define(stage, f"/{name}")
    prim = material.GetPrim()
    stage.SetDefaultPrim(prim)
    prim.ApplyAPI("MeasuredBrdfAPI")
    inputs = {
        "usdBrdf:table": (Sdf.ValueTypeNames.Asset, Sdf.AssetPath(table_asset)),
        "usdBrdf:scale": (Sdf.ValueTypeNames.Float, 1.0),
        "usdBrdf:tint": (Sdf.ValueTypeNames.Color3f, Gf.Vec3f(1.0, 1.0, 1.0)),
        "usdBrdf:tangentRotation": (Sdf.ValueTypeNames.Float, 0.0),
    }
    interface = {key: material.CreateInput(key, vtype) for key, (vtype, _) in inputs.items()}
    for key, (_, value) in inputs.items():
        if not (payload and key == "usdBrdf:table"):
            interface[key].Set(value)
    for attr, value in _provenance(table).items():
        prim.GetAttribute(attr).Set(value)
    prim.GetAttribute("usdBrdf:previewFitError").Set(float(fit.error))

    measured = UsdShade.Shader.Define(stage, f"/{name}/MeasuredBrdf")
    measured.SetSourceAsset(Sdf.AssetPath(f"../shaders/{SHADER_ID}.usda"), SOURCE_TYPE)
    measured.SetSourceAssetSubIdentifier(SHADER_ID, SOURCE_TYPE)
    for key, (vtype, _) in inputs.items():
        shader_input = measured.CreateInput(key.split(":", 1)[1], vtype)
        shader_input.ConnectToSource(interface[key])
        if payload and key == "usdBrdf:table":
            shader_input.Set(Sdf.AssetPath(preview_asset or table_asset))   # payload unloaded: the preview
    material.CreateSurfaceOutput(SOURCE_TYPE).ConnectToSource(
        measured.CreateOutput("surface", Sdf.ValueTypeNames.Token))

    preview = UsdShade.Shader.Define(stage, f"/{name}/PreviewSurface")
    preview.CreateIdAttr("UsdPreviewSurface")
    author_preview(preview, fit.surface)      # metallic workflow, metallic 0, ior: usd_brdf.usd.fallback
    material.CreateSurfaceOutput().ConnectToSource(preview.CreateOutput("surface", Sdf.ValueTypeNames.Token))

    if mdl is not None:
        _mdl_surface(material, interface, *mdl)
    if openpbr is not None:     # the mtlx context: the OpenPBR Surface fit (usd_brdf.usd.mtlx)
        from .mtlx import author_openpbr

        prim.GetAttribute("usdBrdf:openPbrFitError").Set(float(openpbr.error))
        author_openpbr(stage, material, openpbr.surface)
    if payload:
        prim.GetPayloads().AddPayload(Sdf.Payload(payload))
    return stage.GetRootLayer().ExportToString()


def _mdl_surface(material, interface, module: str, subidentifier: str, parameters: dict[str, str]) -> None:
    """The ``mdl`` render context: an MDL source-asset shader (Omniverse's convention) whose
    ``parameters`` (module parameter by Material input: tint, scale, tangent rotation)
    connect to the Material's interface."""
    from pxr import Sdf, UsdShade

    shader = UsdShade.Shader.Define(material.GetPrim().GetStage(), material.GetPath().AppendChild("MdlSurface"))
    shader.SetSourceAsset(Sdf.AssetPath(module), "mdl")
    shader.SetSourceAssetSubIdentifier(subidentifier, "mdl")
    for usd_input, parameter in parameters.items():
        source = interface[usd_input]
        shader.CreateInput(parameter, source.GetTypeName()).ConnectToSource(source)
    material.CreateSurfaceOutput("mdl").ConnectToSource(shader.CreateOutput("out", Sdf.ValueTypeNames.Token))


def root_layer_text(name: str, versions: list[int], selected: int) -> str:
    """The root layer: defaultPrim, kind, assetInfo, and the version variant set.

    Authored with the Sdf API, so nothing is composed (the relative references
    resolve only once the layer sits in the asset root). ``assetInfo.version`` is
    authored in each variant, so it reads the selected version's.
    """
    from pxr import Kind, Sdf

    layer = Sdf.Layer.CreateAnonymous(f"{name}.usda")
    set_stage_metrics(layer)
    prim = Sdf.PrimSpec(layer, name, Sdf.SpecifierDef, "Material")
    layer.defaultPrim = name
    prim.kind = Kind.Tokens.component
    prim.assetInfo = {"name": name, "identifier": Sdf.AssetPath(f"./{name}.usda")}
    vset = Sdf.VariantSetSpec(prim, "version")
    for v in versions:
        variant = Sdf.VariantSpec(vset, f"v{v:03d}")
        variant.primSpec.assetInfo = {"version": f"v{v:03d}"}
        variant.primSpec.referenceList.Prepend(Sdf.Reference(f"./v{v:03d}/{name}.usda"))
    prim.variantSetNameList.Prepend("version")
    prim.variantSelections["version"] = f"v{selected:03d}"
    return layer.ExportToString()


def _provenance(table) -> dict[str, object]:
    resample = table.provenance.get("resample", {})
    raw = table.provenance.get("raw", {}) or resample.get("raw", {})
    if resample.get("method"):
        method = resample["method"]
    elif table.provenance.get("import"):
        method = "imported"
    elif table.provenance.get("source") == "model":
        method = "analytic"
    else:
        method = "none"
    return {
        "usdBrdf:provenance:rawDigest": str(resample.get("raw_sha256", "")),
        "usdBrdf:provenance:device": str(raw.get("device", "")),
        "usdBrdf:provenance:sampleName": str(raw.get("material", table.provenance.get("model", ""))),
        "usdBrdf:provenance:measurementDate": str(raw.get("started", raw.get("date", ""))),
        "usdBrdf:provenance:resampleMethod": method,
        "usdBrdf:provenance:resampleError": float(resample.get("residual_vs_samples", {}).get("median", 0.0)),
    }


def table_suffix(table_path: Path) -> str:
    """The stored table's extension: the source's, lower-cased (the format is read from it)."""
    return table_path.suffix.lower()


def package(layer: Path, out: Path) -> None:
    """Package ``layer`` and its dependencies as the usdz ``out``: for an asset's root layer,
    every version, each stored table once; refused when any dependency lies outside the
    layer's folder (``..`` out, absolute, URL, symlink out).

    Every path is relative and inside the folder, so files keep their places and no path
    is rewritten. The ``mdl`` render context is left out (its shader specs dropped from the
    packaged copies of the layers, its module and .mbsdf not packed): a usdz holds only
    USD, image and audio files (UsdUtils' FileExtensionValidator).
    """
    import tempfile

    from pxr import Sdf, UsdUtils

    require_contained(layer, layer.parent)
    layers, assets, unresolved = UsdUtils.ComputeAllDependencies(Sdf.AssetPath(str(layer)))
    if unresolved:
        raise UsdError(f"{layer}: cannot package: @{unresolved[0]}@ does not resolve")
    folder = layer.resolve().parent
    names = {Path(x.realPath).resolve().relative_to(folder).as_posix(): x for x in layers}
    for a in assets:
        if Path(a).suffix.lower() != ".mdl":
            names.setdefault(Path(a).resolve().relative_to(folder).as_posix(), None)
    tmp = out.with_name(f".{out.stem}.tmp.usdz")
    writer = Sdf.ZipFileWriter.CreateNew(str(tmp))
    try:
        with tempfile.TemporaryDirectory(prefix="usd-brdf-usdz-") as scratch:
            for i, (name, sdf_layer) in enumerate(names.items()):     # the root layer first: a usdz opens it
                source = folder / name
                if sdf_layer is not None and _has_mdl(sdf_layer):
                    source = Path(scratch) / f"{i}{source.suffix}"
                    source.write_text(_without_mdl(sdf_layer))
                if not writer.AddFile(str(source), name):
                    raise UsdError(f"{out}: usdz packaging failed at {name}")
            writer.Save()
    except BaseException:
        writer.Discard()
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, out)


def _mdl_specs(layer) -> list:
    """The paths of ``layer``'s MDL source-asset shader specs and ``outputs:mdl:surface`` attributes."""
    found = []

    def visit(path) -> None:
        if path.IsPrimPath():
            spec = layer.GetPrimAtPath(path)
            if spec and "info:mdl:sourceAsset" in spec.attributes:
                found.append(path)
        elif path.IsPropertyPath() and path.name == "outputs:mdl:surface":
            found.append(path)

    layer.Traverse(layer.pseudoRoot.path, visit)
    return found


def _has_mdl(layer) -> bool:
    return bool(_mdl_specs(layer))


def _without_mdl(layer) -> str:
    """``layer``'s text without its MDL shaders and ``outputs:mdl:surface`` outputs."""
    from pxr import Sdf

    copy = Sdf.Layer.CreateAnonymous(".usda")
    copy.TransferContent(layer)
    edit = Sdf.BatchNamespaceEdit()
    for path in _mdl_specs(copy):
        edit.Add(path, Sdf.Path.emptyPath)          # remove
    if not copy.Apply(edit):
        raise UsdError(f"{layer.identifier}: cannot leave the mdl context out of the usdz copy")
    return copy.ExportToString()
