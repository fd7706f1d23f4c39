"""UsdLux lights and the UsdGeom.Camera as the tracer's lights and camera, in world space.

Lights: DomeLight (its lat-long texture read with OIIO and converted into the working
space; also the legacy ``DomeLight_1`` with its ``poleAxis``), DistantLight, SphereLight
and RectLight. Radiance is ``intensity * 2^exposure * color`` (USD colours: linear
Rec.709) in W/(m^2 sr); ``normalize`` divides by the area (sphere, rect) or turns the
value into the irradiance the light gives a facing surface (distant, W/m^2): see
:mod:`.lights`. The camera is the one named, else the first found.
"""

from __future__ import annotations

import numpy as np

from ..color.names import LINEAR_REC709
from ..errors import SceneError
from ..latlong import read_latlong
from .camera import Camera
from .environment import Environment
from .lights import DistantLight, DomeLight, RectLight, SphereLight

#: +Y pole to +Z: the dome frame of a ``DomeLight_1`` whose pole is Z.
_Y_POLE_TO_Z = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])


def is_light(prim) -> bool:
    """Whether ``prim`` is a light this renderer loads."""
    from pxr import UsdLux

    return prim.IsA(UsdLux.DomeLight) or prim.IsA(UsdLux.DistantLight) or prim.IsA(UsdLux.SphereLight) \
        or prim.IsA(UsdLux.RectLight) or prim.GetTypeName() == "DomeLight_1"


def light(prim, xforms, time, colors):
    """The tracer light of a UsdLux prim; ``colors`` (a :class:`.scene_materials.ColorConverter`)
    takes its colours into the working space."""
    from pxr import UsdLux

    api = UsdLux.LightAPI(prim)
    intensity = float(api.GetIntensityAttr().Get(time))
    exposure = float(api.GetExposureAttr().Get(time))
    color = np.asarray(api.GetColorAttr().Get(time), dtype=np.float64)
    normalize = bool(api.GetNormalizeAttr().Get(time))
    radiance = colors.rgb(intensity * 2.0 ** exposure * color, LINEAR_REC709)
    m = np.array(xforms.GetLocalToWorldTransform(prim), dtype=np.float64)
    if prim.IsA(UsdLux.DomeLight) or prim.GetTypeName() == "DomeLight_1":
        return _dome(prim, time, colors, radiance, _rotation(m))
    if prim.IsA(UsdLux.DistantLight):
        return _distant(prim, time, radiance, normalize, _rotation(m))
    if prim.IsA(UsdLux.SphereLight):
        return _sphere(prim, time, radiance, normalize, m)
    return _rect(prim, time, radiance, normalize, m)


def _rotation(m: np.ndarray) -> np.ndarray:
    """The rotation part of a 4x4 row-vector transform (rows normalised: scale removed)."""
    return m[:3, :3] / np.linalg.norm(m[:3, :3], axis=1, keepdims=True)


def _dome(prim, time, colors, radiance, rot) -> DomeLight:
    name = str(prim.GetPath())
    file_attr = prim.GetAttribute("inputs:texture:file")
    asset = file_attr.Get(time) if file_attr else None
    if asset is not None and asset.path:
        if not asset.resolvedPath:
            raise SceneError(f"{name}: inputs:texture:file @{asset.path}@ does not resolve")
        space = file_attr.GetColorSpace() or LINEAR_REC709       # linear EXR/HDR: Rec.709 primaries
        if space in ("raw", "auto", "linear"):
            space = LINEAR_REC709
        texture = read_latlong(asset.resolvedPath)
        m = colors.matrix(space)
        if m is not None:
            texture = np.maximum(texture @ m.T.astype(np.float32), 0.0)
        image = texture * radiance[None, None, :].astype(np.float32)
    else:
        image = np.broadcast_to(radiance, (1, 2, 3)).copy()
    to_world = rot
    if prim.GetTypeName() == "DomeLight_1" and _pole_is_z(prim):
        to_world = _Y_POLE_TO_Z @ rot
    return DomeLight(Environment(image, to_world), name)


def _distant(prim, time, radiance, normalize: bool, rot) -> DistantLight:
    from pxr import UsdLux

    angle = float(UsdLux.DistantLight(prim).GetAngleAttr().Get(time))
    direction = rot[2] / np.linalg.norm(rot[2])            # light travels along -Z: it comes from +Z
    if normalize and angle > 0.0:
        cos_max = np.cos(np.radians(0.5 * angle))
        radiance = radiance / (2.0 * np.pi * (1.0 - cos_max))    # the value is the irradiance it gives
    return DistantLight(direction, radiance, angle, str(prim.GetPath()))


def _sphere(prim, time, radiance, normalize: bool, m) -> SphereLight:
    from pxr import UsdLux

    radius = float(UsdLux.SphereLight(prim).GetRadiusAttr().Get(time)) * float(np.cbrt(abs(np.linalg.det(m[:3, :3]))))
    if normalize:
        radiance = radiance / (4.0 * np.pi * radius ** 2)
    return SphereLight(m[3, :3].copy(), radius, radiance, str(prim.GetPath()))


def _rect(prim, time, radiance, normalize: bool, m) -> RectLight:
    from pxr import UsdLux

    rect = UsdLux.RectLight(prim)
    width, height = float(rect.GetWidthAttr().Get(time)), float(rect.GetHeightAttr().Get(time))
    ex, ey = 0.5 * width * m[0, :3], 0.5 * height * m[1, :3]
    name = str(prim.GetPath())
    light = RectLight(m[3, :3].copy(), ex, ey, radiance, name)
    if normalize:
        light = RectLight(light.center, ex, ey, radiance / light.area, name)
    return light


def _pole_is_z(prim) -> bool:
    from pxr import UsdGeom

    pole = prim.GetAttribute("poleAxis").Get() if prim.GetAttribute("poleAxis") else "scene"
    return pole == "Z" or (pole == "scene" and UsdGeom.GetStageUpAxis(prim.GetStage()) == UsdGeom.Tokens.z)


def camera(stage, cameras, name, xforms, time, source) -> Camera | None:
    """The camera named ``name`` (a prim path), else the first of ``cameras``, else None."""
    from pxr import UsdGeom

    if name is not None:
        prim = stage.GetPrimAtPath(name)
        if not prim or not prim.IsA(UsdGeom.Camera):
            raise SceneError(f"{source}: --camera {name}: no such UsdGeom.Camera")
    elif cameras:
        prim = cameras[0]
    else:
        return None
    cam = UsdGeom.Camera(prim)
    m = np.array(xforms.GetLocalToWorldTransform(prim), dtype=np.float64)
    clip = cam.GetClippingRangeAttr().Get(time)
    return Camera(m, float(cam.GetFocalLengthAttr().Get(time)), float(cam.GetHorizontalApertureAttr().Get(time)),
                  (float(clip[0]), float(clip[1])), str(prim.GetPath()))
