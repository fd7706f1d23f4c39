"""PNG figures of raw samples and tables (matplotlib, Agg).

Every figure shows degrees on its angle axes and 1/sr on its value axes (f, no
cosine), uses perceptually uniform colour maps (viridis for values, twilight for
azimuths, which is cyclic), and can use a log scale. Kinds:

* ``runs``: raw samples at one incident direction, f against theta_o, one line per
  azimuth plane; flagged samples marked (the classic raw-data view).
* ``polar``: a polar heat map of the outgoing hemisphere for one incident direction
  (a table evaluated on a grid, or the raw samples as dots).
* ``lobe``: the 3D lobe, the surface ``f(wi, wo) * wo``.
* ``compare``: raw samples (green) over a table's curves in the same planes; for a
  table alone, or an incident direction that was never measured, the curves only.
* ``coverage``: measured directions: incident directions and the outgoing samples of
  each, on a polar chart (r = theta, angle = phi).
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm, Normalize  # noqa: E402

from ..atomic import atomic_path  # noqa: E402
from ..errors import UsdBrdfError  # noqa: E402
from ..frames import spherical_to_direction  # noqa: E402
from ..raw import Flag, RawSamples  # noqa: E402
from ..raw.structure import Incident, incident_directions  # noqa: E402
from ..table import BrdfTable  # noqa: E402
from . import PLOT_KINDS  # noqa: E402

KINDS = PLOT_KINDS
VALUE_CMAP = "viridis"
AZIMUTH_CMAP = "turbo"   # planes get colours by rank, far apart along a non-cyclic map
NEAR_DEG = 3.0  # a measured incident direction this close counts as the one asked for


class PlotError(UsdBrdfError):
    """A figure that cannot be drawn as asked."""


def _channel(channels: tuple[str, ...], name: str | None) -> int | None:
    """Index of the channel to show, or None for the mean over channels."""
    if name is None:
        return None
    if name not in channels:
        raise PlotError(f"channel {name!r} not in {list(channels)}")
    return channels.index(name)


def _value(v: np.ndarray, k: int | None) -> np.ndarray:
    return v.mean(axis=1) if k is None else v[:, k]


def _label(channels, k) -> str:
    return f"f ({'mean of ' + ','.join(channels) if k is None else channels[k]}) [1/sr]"


def nearest_incident(samples: RawSamples, theta_i: float, phi_i: float) -> Incident:
    """The measured incident direction nearest to (theta_i, phi_i) radians, within NEAR_DEG."""
    groups = incident_directions(samples)
    want = spherical_to_direction(theta_i, phi_i)
    ang = [np.degrees(np.arccos(np.clip(spherical_to_direction(g.theta_i, g.phi_i) @ want, -1, 1))) for g in groups]
    if not groups or min(ang) > NEAR_DEG:
        have = ", ".join(f"{np.degrees(g.theta_i):.0f},{np.degrees(g.phi_i) % 360:.0f}" for g in groups)
        raise PlotError(f"no measured incident direction within {NEAR_DEG} deg of "
                        f"{np.degrees(theta_i):.1f},{np.degrees(phi_i):.1f}; measured: {have}")
    return groups[int(np.argmin(ang))]


def _save(fig, path: str | os.PathLike) -> None:
    with atomic_path(Path(path)) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def _title(ax, what: str, theta_i: float, phi_i: float) -> None:
    ax.set_title(f"{what}   incident theta_i = {np.degrees(theta_i):.1f} deg, phi_i = "
                 f"{np.degrees(phi_i) % 360:.1f} deg", fontsize=10)


# --- kinds -------------------------------------------------------------------------


def plot_runs(samples: RawSamples, theta_i, phi_i, out, log=True, channel=None, table: BrdfTable | None = None):
    """f against theta_o per azimuth plane at the nearest measured incident direction."""
    g = nearest_incident(samples, theta_i, phi_i)
    k = _channel(samples.channels, channel)
    fig, ax = plt.subplots(figsize=(8.5, 5.0), constrained_layout=True)
    colours = _plane_colours([run.phi_o for run in g.runs])
    for run, colour in zip(g.runs, colours):
        idx = run.index
        t, v = np.degrees(samples.theta_o[idx]), _value(samples.values[idx], k)
        bad = (samples.flags[idx] & Flag.excluded()) != 0
        ax.plot(t[~bad], v[~bad], "-o", ms=2.5, lw=0.9, color=colour)
        if table is not None:
            _table_curve(ax, table, g.theta_i, g.phi_i, run.phi_o, k, colour)
        if np.any(bad):
            ax.plot(t[bad], np.maximum(v[bad], 1e-9), "x", color="crimson", ms=7, mew=1.6)
    ax.plot([], [], "x", color="crimson", label="flagged (outlier, excluded, saturated)")
    if table is not None:
        ax.plot([], [], "-", color="grey", lw=1.4, label="resampled table")
    ax.legend(loc="upper right", fontsize=8)
    _plane_colourbar(fig, ax, [run.phi_o for run in g.runs], colours)
    _axes_runs(ax, samples.channels, k, log)
    _title(ax, "raw samples per azimuth plane", g.theta_i, g.phi_i)
    _save(fig, out)


def _plane_colours(phis) -> list:
    """One colour per plane, by rank along :data:`AZIMUTH_CMAP` (neighbours in azimuth differ)."""
    cmap = plt.get_cmap(AZIMUTH_CMAP)
    n = len(phis)
    return [cmap(0.05 + 0.9 * r / max(n - 1, 1)) for r in range(n)]


def _plane_colourbar(fig, ax, phis, colours) -> None:
    """A discrete colour bar: one swatch per plane, labelled with its azimuth (every other when many)."""
    from matplotlib.colors import BoundaryNorm, ListedColormap

    n = len(phis)
    sm = plt.cm.ScalarMappable(norm=BoundaryNorm(np.arange(n + 1) - 0.5, n), cmap=ListedColormap(colours))
    bar = fig.colorbar(sm, ax=ax, label="plane azimuth phi_o [deg]")
    step = 1 if n <= 16 else 2
    bar.set_ticks(np.arange(0, n, step))
    bar.set_ticklabels([f"{np.degrees(p) % 360:.0f}" for p in phis][::step])
    bar.ax.tick_params(labelsize=7)


def _axes_runs(ax, channels, k, log):
    ax.set_xlabel("theta_o [deg]")
    ax.set_ylabel(_label(channels, k))
    ax.set_xlim(0, 90)
    if log:
        ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.25)


def _table_curve(ax, table, theta_i, phi_i, phi_o, k, colour, style="-", lw=1.4):
    t = np.radians(np.linspace(0.0, 89.0, 180))
    wi = spherical_to_direction(theta_i, phi_i)
    wo = spherical_to_direction(t, np.full_like(t, phi_o))
    v = _value(table.eval(np.broadcast_to(wi, wo.shape), wo).astype(np.float64), k)
    ax.plot(np.degrees(t), np.maximum(v, 1e-9), style, color=colour, lw=lw)


def plot_compare(samples: RawSamples | None, table: BrdfTable, theta_i, phi_i, out, log=True, channel=None,
                 planes_deg=(0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0)):
    """Raw samples (green) over the table's curves; curves alone where nothing was measured."""
    k = _channel(table.channels, channel)
    fig, ax = plt.subplots(figsize=(8.5, 5.0), constrained_layout=True)
    measured = None
    if samples is not None:
        try:
            measured = nearest_incident(samples, theta_i, phi_i)
        except PlotError:
            measured = None
    if measured is not None:
        theta_i, phi_i = measured.theta_i, measured.phi_i
        phis = [run.phi_o for run in measured.runs]
        for run, colour in zip(measured.runs, _plane_colours(phis)):
            idx = run.index[(samples.flags[run.index] & Flag.excluded()) == 0]
            _table_curve(ax, table, theta_i, phi_i, run.phi_o, k, colour)
            ax.plot(np.degrees(samples.theta_o[idx]), _value(samples.values[idx], k), "o", ms=3,
                    color="limegreen", mec="darkgreen", mew=0.4)
        ax.plot([], [], "o", color="limegreen", mec="darkgreen", label="raw samples")
        note = "measured incident direction"
    else:
        phis = [(np.radians(p) + phi_i) % (2 * np.pi) for p in planes_deg]
        for phi_o, colour in zip(phis, _plane_colours(phis)):
            _table_curve(ax, table, theta_i, phi_i, phi_o, k, colour)
        note = "incident direction never measured: table only"
    ax.plot([], [], "-", color="grey", label="resampled table")
    ax.legend(loc="upper right", fontsize=8, title=note, title_fontsize=8)
    _plane_colourbar(fig, ax, phis, _plane_colours(phis))
    _axes_runs(ax, table.channels, k, log)
    _title(ax, "raw samples over the table", theta_i, phi_i)
    _save(fig, out)


def _raw_incident(samples: RawSamples, theta_i, phi_i, channel):
    """The nearest measured incident direction: its angles, the channel, usable samples, values."""
    g = nearest_incident(samples, theta_i, phi_i)
    k = _channel(samples.channels, channel)
    idx = g.index[(samples.flags[g.index] & Flag.excluded()) == 0]
    return g.theta_i, g.phi_i, k, idx, _value(samples.values[idx], k)


def _table_hemisphere(table: BrdfTable, theta_i, phi_i, k, n_theta, n_phi):
    """A table looked up over a (theta_o, phi_o) grid for one incident direction."""
    tt, pp, wo = _hemisphere_grid(n_theta, n_phi)
    wi = np.broadcast_to(spherical_to_direction(theta_i, phi_i), wo.shape)
    return tt, pp, wo, _value(table.eval(wi, wo).astype(np.float64), k)


def _lobe_radius(v: np.ndarray, log: bool) -> np.ndarray:
    """Radius of the lobe surface: f, or decades of f above 1e-4 of its peak on a log scale."""
    return np.log10(np.maximum(v / max(v.max(), 1e-30), 1e-4)) + 4.0 if log else v


def _polar_theta_axis(ax) -> None:
    """A polar chart's radius as theta in degrees, 0 (the normal) to 90 (the horizon)."""
    ax.set_ylim(0, 90)
    ax.set_yticks([30, 60, 90])
    ax.set_yticklabels(["30", "60", "90 deg"], fontsize=8)


def _hemisphere_grid(n_theta=90, n_phi=180):
    t = np.radians(np.linspace(0.0, 89.5, n_theta))
    p = np.linspace(0.0, 2 * np.pi, n_phi)
    tt, pp = np.meshgrid(t, p, indexing="ij")
    return tt, pp, spherical_to_direction(tt.ravel(), pp.ravel())


def _norm(v, log):
    v = v[np.isfinite(v) & (v > 0)]
    if len(v) == 0:
        return Normalize(0, 1)
    return LogNorm(max(v.min(), v.max() * 1e-4), v.max()) if log else Normalize(0, v.max())


def plot_polar(source, theta_i, phi_i, out, log=True, channel=None):
    """Polar heat map of f over the outgoing hemisphere (r = theta_o, angle = phi_o)."""
    fig = plt.figure(figsize=(6.8, 6.0), constrained_layout=True)
    ax = fig.add_subplot(projection="polar")
    channels = source.channels
    if isinstance(source, BrdfTable):
        k = _channel(channels, channel)
        tt, pp, _, v = _table_hemisphere(source, theta_i, phi_i, k, 90, 180)
        v = v.reshape(tt.shape)
        norm = _norm(v, log)
        mesh = ax.pcolormesh(pp, np.degrees(tt), np.where(v > 0, v, np.nan), cmap=VALUE_CMAP, norm=norm,
                             shading="auto")
    else:
        theta_i, phi_i, k, idx, v = _raw_incident(source, theta_i, phi_i, channel)
        norm = _norm(v, log)
        mesh = ax.scatter(source.phi_o[idx], np.degrees(source.theta_o[idx]), c=v, s=9, cmap=VALUE_CMAP, norm=norm)
    mirror = ([phi_i + np.pi], [np.degrees(theta_i)])
    ax.plot(*mirror, "+", color="black", ms=16, mew=4.0, zorder=6)     # a white cross on a black one:
    ax.plot(*mirror, "+", color="white", ms=14, mew=1.6, zorder=7)     # seen on any colour
    _polar_theta_axis(ax)
    ax.set_xlabel("phi_o [deg] around, theta_o [deg] outward; + marks the mirror direction", fontsize=8)
    fig.colorbar(mesh, ax=ax, shrink=0.8, label=_label(channels, k))
    _title(ax, "outgoing hemisphere", theta_i, phi_i)
    _save(fig, out)


def plot_lobe(source, theta_i, phi_i, out, log=False, channel=None):
    """The 3D lobe: the surface f(wi, wo) * wo, coloured by f."""
    fig = plt.figure(figsize=(8.0, 6.8), constrained_layout=True)
    ax = fig.add_subplot(projection="3d")
    channels = source.channels
    if isinstance(source, BrdfTable):
        k = _channel(channels, channel)
        tt, pp, wo, v = _table_hemisphere(source, theta_i, phi_i, k, 60, 120)
        r = _lobe_radius(v, log)
        xyz = (wo * r[:, None]).reshape(*tt.shape, 3)
        norm = _norm(v, log)
        colours = plt.get_cmap(VALUE_CMAP)(norm(v.reshape(tt.shape)))
        ax.plot_surface(xyz[..., 0], xyz[..., 1], xyz[..., 2], facecolors=colours, linewidth=0, antialiased=True,
                        rstride=1, cstride=1, shade=False)
    else:
        theta_i, phi_i, k, idx, v = _raw_incident(source, theta_i, phi_i, channel)
        wo = spherical_to_direction(source.theta_o[idx], source.phi_o[idx])
        r = _lobe_radius(v, log)
        norm = _norm(v, log)
        ax.scatter(*(wo * r[:, None]).T, c=v, cmap=VALUE_CMAP, norm=norm, s=6)
    wi = spherical_to_direction(theta_i, phi_i)
    span = ax.get_zlim()[1]
    ax.plot([0, wi[0] * span], [0, wi[1] * span], [0, wi[2] * span], color="orange", lw=2, label="wi (light)")
    ax.legend(loc="upper left", fontsize=8)
    _equal_aspect(ax)
    unit = "radius f in 1/sr" if not log else "radius: decades of f above 1e-4 of its peak"
    ax.set_xlabel("x (warp)", fontsize=8, labelpad=6)
    ax.set_ylabel("y", fontsize=8, labelpad=6)
    ax.set_zlabel("z (normal)", fontsize=8, labelpad=6)
    ax.tick_params(labelsize=7)
    fig.text(0.02, 0.02, f"the surface r(wo) wo, {unit}", fontsize=8)
    fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=VALUE_CMAP), ax=ax, shrink=0.6, label=_label(channels, k))
    _title(ax, "lobe f(wi, wo) wo", theta_i, phi_i)
    _save(fig, out)


def _equal_aspect(ax) -> None:
    """One unit is one unit on all three axes (a lobe keeps its shape), the box fitted to the data."""
    lo = np.array([ax.get_xlim()[0], ax.get_ylim()[0], ax.get_zlim()[0]])
    hi = np.array([ax.get_xlim()[1], ax.get_ylim()[1], ax.get_zlim()[1]])
    ax.set_box_aspect(np.maximum(hi - lo, 1e-9))


def plot_coverage(samples: RawSamples, out, **_):
    """Measured directions: outgoing samples per incident direction, and the incident directions."""
    fig = plt.figure(figsize=(7.0, 6.2), constrained_layout=True)
    ax = fig.add_subplot(projection="polar")
    groups = incident_directions(samples)
    cmap = plt.get_cmap("tab20")
    for n, g in enumerate(groups):
        idx = g.index
        ax.scatter(samples.phi_o[idx], np.degrees(samples.theta_o[idx]), s=1.5, color=cmap(n % 20), alpha=0.6)
        ax.scatter([g.phi_i], [np.degrees(g.theta_i)], s=70, marker="*", color=cmap(n % 20), edgecolor="black",
                   linewidth=0.6, zorder=5)
    bad = (samples.flags & Flag.excluded()) != 0
    ax.scatter(samples.phi_o[bad], np.degrees(samples.theta_o[bad]), s=14, marker="x", color="crimson", zorder=6)
    ax.scatter([], [], s=8, color="grey", label="outgoing samples (colour: their incident direction)")
    ax.scatter([], [], s=70, marker="*", color="grey", edgecolor="black", linewidth=0.6, label="incident direction")
    ax.scatter([], [], s=14, marker="x", color="crimson", label="flagged (not used)")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=3, fontsize=7, frameon=False)
    _polar_theta_axis(ax)
    ax.set_title(f"coverage: {len(samples)} samples, {len(groups)} incident directions (stars), "
                 f"{int(bad.sum())} flagged (x)", fontsize=10)
    ax.set_xlabel("phi [deg] around, theta [deg] outward; dots: outgoing directions", fontsize=8)
    _save(fig, out)


def plot(kind: str, source, out, incident=(0.0, 0.0), log=True, channel=None, table=None) -> None:
    """Dispatch on ``kind`` (see :data:`KINDS`); ``source`` is RawSamples or a BrdfTable."""
    theta_i, phi_i = incident
    is_raw = isinstance(source, RawSamples)
    if kind not in KINDS:
        raise PlotError(f"unknown plot kind {kind!r}; known: {', '.join(KINDS)}")
    if kind in ("runs", "coverage") and not is_raw:
        raise PlotError(f"--kind {kind} needs raw samples, not a table")
    if kind == "runs":
        plot_runs(source, theta_i, phi_i, out, log, channel, table)
    elif kind == "coverage":
        plot_coverage(source, out)
    elif kind == "compare":
        if table is None and not is_raw:
            table = source
        if table is None:
            raise PlotError("--kind compare needs a table (--table TABLE)")
        plot_compare(source if is_raw else None, table, theta_i, phi_i, out, log, channel)
    elif kind == "polar":
        plot_polar(source, theta_i, phi_i, out, log, channel)
    else:
        plot_lobe(source, theta_i, phi_i, out, log, channel)
