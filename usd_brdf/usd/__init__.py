"""USD: the usdBrdf schema plugin and the UsdBrdfMeasured shader definition.

:func:`register` makes both known to the process. It must run before the first
stage opens: USD builds its schema registry once, on first use, and never adds to
it afterwards (:func:`register` checks, and says so if it was too late).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from ..errors import UsdBrdfError

SCHEMA_NAME = "MeasuredBrdfAPI"
SHADER_ID = "UsdBrdfMeasured"
#: The measured shader's Sdr source type on published shaders (``info:usdBrdf:sourceAsset``).
SOURCE_TYPE = "usdBrdf"


class UsdError(UsdBrdfError):
    """A USD asset, layer or schema registration is not as it must be."""


def tf_error_message(exc: Exception) -> str:
    """The first error of a ``Tf.ErrorException`` without its C++ location: for a parse
    error, ``file.usda:LINE:COL: what``."""
    import re

    found = re.findall(r"Error in '[^']*' at line \d+ in file [^:]+ : '(.*?)'\s*(?=\n\tError in|$)", str(exc), re.S)
    text = found[0] if found else str(exc).strip().splitlines()[-1]
    return " ".join(text.split())


def open_stage(path, what: str | None = None, error: type[Exception] | None = None, composition_errors: bool = True):
    """``path`` opened with payloads loaded, after :func:`register`; a missing file, a
    parse error (``file:line:col``) or, when ``composition_errors``, a composition error
    raises ``error`` (default :class:`UsdError`) with one line naming the file."""
    error = error or UsdError
    register()
    from pxr import Tf, Usd

    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: {what + ' layer ' if what else ''}not found")
    kind = f"a USD {what} layer" if what else "USD"
    try:
        stage = Usd.Stage.Open(str(path), Usd.Stage.LoadAll)
    except Tf.ErrorException as exc:
        raise error(f"{path}: cannot be opened as {kind}: {tf_error_message(exc)}") from None
    if stage is None:
        raise error(f"{path}: cannot be opened as {kind}")
    errors = stage.GetCompositionErrors() if composition_errors else []
    if errors:
        raise error(f"{path}: composition error: {errors[0]}")
    return stage


def plugin_dir() -> Path:
    """The folder holding the schema's plugInfo.json (repository layout or installed package)."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parents[1] / "schemas" / "usdBrdf", here.parent / "schemas" / "usdBrdf"):
        if (candidate / "plugInfo.json").is_file():
            return candidate
    raise UsdError(f"usdBrdf schema plugin: plugInfo.json not found beside {here}")


def set_stage_metrics(layer, up_axis: str = "Y", meters_per_unit: float = 0.01) -> None:
    """upAxis and metersPerUnit on an Sdf layer (UsdGeom's fallbacks unless given), as validators require."""
    layer.pseudoRoot.SetInfo("upAxis", up_axis)
    layer.pseudoRoot.SetInfo("metersPerUnit", float(meters_per_unit))


def environment() -> dict[str, str]:
    """The variables that make another process (usdview, usdcat, a DCC) see the schema and shader.

    ``PXR_PLUGINPATH_NAME`` finds the schema plugin; Sdr's filesystem discovery
    finds the shader definition in ``shaders/``. Path lists are prepended to existing values;
    ``TF_ENV_SETTING_ALERTS_ENABLED=0`` keeps USD from printing a banner for each
    overridden setting in every tool started from that shell.
    """
    folder = plugin_dir()
    return {"PXR_PLUGINPATH_NAME": str(folder), "PXR_SDR_FS_PLUGIN_SEARCH_PATHS": str(folder / "shaders"),
            "PXR_SDR_FS_PLUGIN_ALLOWED_EXTS": "usda", "TF_ENV_SETTING_ALERTS_ENABLED": "0"}


#: The variables that hold ':'-separated lists (prepended to); the others are set.
PATH_LISTS = ("PXR_PLUGINPATH_NAME", "PXR_SDR_FS_PLUGIN_SEARCH_PATHS", "PXR_SDR_FS_PLUGIN_ALLOWED_EXTS")


def shell_exports(env: dict[str, str] | None = None) -> str:
    """``export`` lines for a POSIX shell, each prepending to the variable's current value."""
    import shlex

    lines = []
    for key, value in (env or environment()).items():
        prepend = key in PATH_LISTS
        lines.append(f'export {key}={shlex.quote(value)}' + (f'"${{{key}:+:${key}}}"' if prepend else ""))
    return "\n".join(lines)


@lru_cache(maxsize=1)
def register() -> Path:
    """Register the schema plugin and the shader definition; returns the plugin folder.

    The shader definition is found by the same filesystem discovery ``usd-brdf env``
    sets up (``Sdr.FsHelpersDiscoverShaderNodes`` on :func:`plugin_dir`'s ``shaders``),
    so Sdr sees the same node, source type ``''`` (UsdShade's parser of ``.usda``
    definitions has none: it parses any source type), either way; so are the interface
    definitions of the MaterialX nodes the ``mtlx`` context authors
    (:mod:`usd_brdf.usd.sdr_mtlx`, in ``shaders/materialx``), for each id this process's
    Sdr does not know already. Published shaders do
    not depend on either: they name the asset's own copy of the definition
    (``info:usdBrdf:sourceAsset``, :data:`SOURCE_TYPE`).
    """
    from pxr import Plug, Sdr, Usd

    folder = plugin_dir()
    Plug.Registry().RegisterPlugins(str(folder))
    if not Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(SCHEMA_NAME):
        raise UsdError(f"{folder / 'plugInfo.json'}: {SCHEMA_NAME} is not in USD's schema registry; "
                       "usd_brdf.usd.register() must run before the first stage is opened")
    registry = Sdr.Registry()
    if not registry.GetShaderNodeByIdentifier(SHADER_ID):
        for result in Sdr.FsHelpersDiscoverShaderNodes([str(folder / "shaders")], ["usda"], True):
            if result.identifier == SHADER_ID:
                registry.AddDiscoveryResult(result)
        if not registry.GetShaderNodeByIdentifier(SHADER_ID):
            raise UsdError(f"{shader_definition()}: Sdr found no shader {SHADER_ID} in it")
    from .sdr_mtlx import register_definitions

    register_definitions(registry, folder)  # the mtlx context's ND_ nodes, where no usdMtlx defines them
    return folder


def shader_definition() -> Path:
    """The UsdBrdfMeasured shader's Sdr definition file (copied into every published asset)."""
    return plugin_dir() / "shaders" / f"{SHADER_ID}.usda"
