"""Publishing a BRDF table as a versioned USD material asset.

Layout (``OUT/NAME`` is the asset root; nothing is ever written outside it)::

    NAME/NAME.usda              root layer: defaultPrim /NAME, kind component, assetInfo,
                                variant set "version" with one variant per version
    NAME/v001/NAME.usda         the version's layer: the Material and its two shaders
    NAME/v001/tables/TABLE      the table, copied in
    NAME/v001/NAME.usdz         (--usdz) the version packaged

Versions live side by side in versioned folders, and the root layer's ``version``
variant set selects one (the newest by default), so a shot that references the root
layer can switch versions without re-authoring anything. The Material has
MeasuredBrdfAPI applied and filled: ``outputs:usdBrdf:surface`` drives the
UsdBrdfMeasured shader, whose inputs connect to the Material's interface inputs
(one source of truth for the table path); ``outputs:surface`` drives a
UsdPreviewSurface fitted to the table (:func:`usd_brdf.models.preview.fit_preview`),
its fit error recorded on the Material. A version folder appears whole or not at all
(built beside its final place, then swapped in by one rename,
:func:`usd_brdf.atomic.replace_dir`); the root layer is written atomically after it, so
after a kill at any point the root layer names only versions whose folders are whole.
The asset folder is never a symlink: publish refuses to write through one.
"""

from __future__ import annotations

import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

from ..atomic import replace_dir, staging_dir, write_bytes_atomic
from . import UsdError, register, set_stage_metrics
from .paths import require_contained

VERSION_RE = re.compile(r"^v(\d{3,})$")


@dataclass(frozen=True)
class Published:
    root_layer: Path
    version_layer: Path
    version: int
    preview_fit_error: float
    usdz: Path | None
    energy: object = None        # usd_brdf.table.energy.EnergyCheck of the table

    def warnings(self, table: str) -> list[str]:
        """The energy-gain warning, if the table gains energy (publish never changes the table)."""
        if not (self.energy is not None and self.energy.gains):
            return []
        return [self.energy.warning(table).replace("`--energy clamp`", "`usd-brdf table convert --energy clamp`")]

    def summary(self) -> str:
        return (f"wrote {self.root_layer} (version v{self.version:03d}: {self.version_layer}"
                + (f", {self.usdz}" if self.usdz else "") + f"); preview fit error {self.preview_fit_error:.1%}")


def publish(table_path: str | os.PathLike, name: str, out_dir: str | os.PathLike, version: int | None = None,
            usdz: bool = False, force: bool = False) -> Published:
    """Publish ``table_path`` as version ``version`` (default: the next) of asset ``name`` under ``out_dir``."""
    register()
    from pxr import Sdf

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
    staging = staging_dir(root / tag)
    try:
        (staging / "tables").mkdir()
        copied = staging / "tables" / table_file_name(table_path)
        shutil.copyfile(table_path, copied)     # the content, never a link: the asset stands alone
        _fsync(copied)
        layer = staging / f"{name}.usda"
        write_bytes_atomic(layer, version_layer_text(name, f"./tables/{copied.name}", table, fit).encode())
        require_contained(layer, staging)
        if usdz:
            package(layer, staging / f"{name}.usdz")
        replace_dir(staging, root / tag)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    versions = sorted(set(existing) | {version})
    root_layer = root / f"{name}.usda"
    write_bytes_atomic(root_layer, root_layer_text(name, versions, max(versions)).encode())
    return Published(root_layer, root / tag / f"{name}.usda", version, fit.error,
                     root / tag / f"{name}.usdz" if usdz else None, check_energy(table))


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


def version_layer_text(name: str, table_asset: str, table, fit) -> str:
    """The version layer: the Material with MeasuredBrdfAPI, the measured shader and the preview fallback."""
    from pxr import Gf, Sdf, Usd, UsdShade

    stage = Usd.Stage.CreateInMemory(f"{name}.usda")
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
        interface[key].Set(value)
    for attr, value in _provenance(table).items():
        prim.GetAttribute(attr).Set(value)
    prim.GetAttribute("usdBrdf:previewFitError").Set(float(fit.error))

    measured = UsdShade.Shader.Define(stage, f"/{name}/MeasuredBrdf")
    measured.CreateIdAttr("UsdBrdfMeasured")
    for key, (vtype, _) in inputs.items():
        measured.CreateInput(key.split(":", 1)[1], vtype).ConnectToSource(interface[key])
    material.CreateSurfaceOutput("usdBrdf").ConnectToSource(measured.CreateOutput("surface", Sdf.ValueTypeNames.Token))

    preview = UsdShade.Shader.Define(stage, f"/{name}/PreviewSurface")
    preview.CreateIdAttr("UsdPreviewSurface")
    s = fit.surface
    preview.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*map(float, s.diffuse_color)))
    preview.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*map(float, s.specular_color)))
    preview.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(float(s.roughness))
    preview.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
    material.CreateSurfaceOutput().ConnectToSource(preview.CreateOutput("surface", Sdf.ValueTypeNames.Token))
    return stage.GetRootLayer().ExportToString()


def root_layer_text(name: str, versions: list[int], selected: int) -> str:
    """The root layer: defaultPrim, kind, assetInfo, and the version variant set.

    Authored with the Sdf API, so nothing is composed (the relative references
    resolve only once the layer sits in the asset root).
    """
    from pxr import Kind, Sdf

    layer = Sdf.Layer.CreateAnonymous(f"{name}.usda")
    set_stage_metrics(layer)
    prim = Sdf.PrimSpec(layer, name, Sdf.SpecifierDef, "Material")
    layer.defaultPrim = name
    prim.kind = Kind.Tokens.component
    tag = f"v{selected:03d}"
    prim.assetInfo = {"name": name, "version": tag, "identifier": Sdf.AssetPath(f"./{name}.usda")}
    vset = Sdf.VariantSetSpec(prim, "version")
    for v in versions:
        variant = Sdf.VariantSpec(vset, f"v{v:03d}")
        variant.primSpec.referenceList.Prepend(Sdf.Reference(f"./v{v:03d}/{name}.usda"))
    prim.variantSetNameList.Prepend("version")
    prim.variantSelections["version"] = tag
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


def table_file_name(table_path: Path) -> str:
    """The copied table's name: the source's, with anything but letters, digits, ``.``, ``_``
    and ``-`` replaced (an ``@`` or a space would need escaping in every asset path)."""
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", table_path.stem).lstrip(".") or "table"
    return stem + table_path.suffix.lower()


def package(layer: Path, out: Path) -> None:
    """Package ``layer`` and its dependencies as the usdz ``out``; refused when any dependency
    lies outside the layer's folder (``..``, absolute, URL, symlink out)."""
    from pxr import Sdf, UsdUtils

    require_contained(layer, layer.parent)
    tmp = out.with_name(f".{out.stem}.tmp.usdz")
    if not UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(layer)), str(tmp)):
        raise UsdError(f"{out}: usdz packaging failed")
    os.replace(tmp, out)


def _fsync(path: Path) -> None:
    with open(path, "rb") as fh:
        os.fsync(fh.fileno())
