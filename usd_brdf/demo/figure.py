"""The demo's picture: the photograph, the measured render, the UsdPreviewSurface
fallback and (when rendered) the OpenPBR Surface fit side by side, each render titled with its verdict and metrics against the
photograph (display-referred images, as the approval reports show them)."""

from __future__ import annotations

from pathlib import Path

from ..compare.approval_report import ApprovalReport


def side_by_side(out: Path, photo_png: Path, measured_png: Path, plastic_png: Path, measured: ApprovalReport,
                 plastic: ApprovalReport, openpbr_png: Path | None = None, openpbr: ApprovalReport | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import OpenImageIO as oiio

    from ..atomic import atomic_path

    def pixels(path):
        buf = oiio.ImageBuf(str(path))
        return buf.get_pixels(oiio.FLOAT)[..., :3]

    def caption(name, report):
        m = report.frame.metrics
        return f"{name}\n{report.verdict.upper()}: FLIP {m.flip_mean:.3f}, ΔE00 {m.de2000_mean:.2f}"

    panels = [(pixels(photo_png), "photograph (8-bit sRGB plate)\nground truth, original probe"),
              (pixels(measured_png), caption("measured table, reconstructed probe", measured)),
              (pixels(plastic_png), caption("UsdPreviewSurface fallback", plastic))]
    if openpbr_png is not None:
        panels.append((pixels(openpbr_png), caption("OpenPBR Surface fit (mtlx)", openpbr)))
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 4.6), dpi=100)
    for ax, (image, title) in zip(axes, panels):
        ax.imshow(image, interpolation="nearest")
        ax.set_title(title, fontsize=10)
        ax.set_axis_off()
    fig.suptitle("silk lining: measured on the (simulated) gonioreflectometer, against the photograph", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
