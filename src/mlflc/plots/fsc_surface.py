"""The ``fsc`` figure: the Fuzzy Suction Controller's control surface (Fig. 3, Lemma 1, E10)."""

from __future__ import annotations

import numpy as np

from .style import new_figure, set_title

#: A light box behind the rule labels, so that they read on the darkest cells of the map.
LABEL_BOX = {"boxstyle": "round,pad=0.1", "facecolor": "white", "alpha": 0.7, "linewidth": 0}

#: Grid points per normalized input for the heat map.
GRID_POINTS = 301


def fsc_figure(run):
    """The FSC output over its normalized inputs E_e, E_c ∈ [−1, 1] as the run configured it.

    A heat map of u(E_e, E_c) with contours at the output levels U_k, the switching line
    E_e + E_c = 0 (the rule diagonal U_0 of Fig. 3) and the rule centres labelled with the
    index k of the U_k they fire. Beside it, the output along the diagonal E_e = E_c, set
    against clip(E_e + E_c, −1, 1) for linear levels, from which it differs (E10).

    Parameters
    ----------
    run : mlflc.run.Run
        The run (:func:`mlflc.plots.data.load_run`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    References
    ----------
    Tu & Lee (2004), Fig. 3 and Lemma 1; docs/paper-notes.md E10.
    """
    from .. import fuzzy

    controller = run.experiment.controller
    levels = fuzzy.output_levels(controller.labels, controller.output_levels)
    n = len(levels)
    h = (n - 1) // 2
    axis = np.linspace(-1.0, 1.0, GRID_POINTS)
    e, ec = np.meshgrid(axis, axis, indexing="xy")
    u = fuzzy.fsc(e, ec, labels=controller.labels, levels=controller.output_levels)

    fig = new_figure(11.5, 5.6)
    ax_map, ax_cut = fig.subplots(1, 2, width_ratios=[1.15, 1.0])
    image = ax_map.imshow(
        u,
        origin="lower",
        extent=(-1, 1, -1, 1),
        cmap="RdBu_r",
        vmin=levels.min(),
        vmax=levels.max(),
        interpolation="bilinear",
        gid="fsc-surface",
    )
    # The extreme levels bound the saturated plateaus (their contours are staircases of the
    # grid) and the middle level is the switching line, drawn on its own.
    inner = np.unique(levels)[1:-1]
    inner = inner[~np.isclose(inner, 0.5 * (levels.min() + levels.max()))]
    contours = (
        ax_map.contour(axis, axis, u, levels=inner, colors="0.15", linewidths=0.6, linestyles="solid")
        if inner.size
        else None
    )
    ax_map.plot([-1, 1], [1, -1], color="black", linewidth=2.0, linestyle="--", gid="switching-line")
    centres = np.linspace(-1.0, 1.0, n)
    for i, ce in enumerate(centres):
        for j, cc in enumerate(centres):
            k = int(np.clip(i + j - h, 0, n - 1)) - h
            # Centres on the edges of the square are drawn whole, not cut by the frame.
            ax_map.plot(ce, cc, "o", color="black", markersize=2.5, clip_on=False)
            # Labels point into the square, so that those on its edges stay inside; they are
            # never clipped (a centre exactly on the frame would count as outside the axes).
            right, up = ce < 0.99, cc < 0.99
            ax_map.annotate(
                f"$U_{{{k}}}$",
                (ce, cc),
                xytext=(3 if right else -3, 3 if up else -3),
                textcoords="offset points",
                fontsize=7,
                ha="left" if right else "right",
                va="bottom" if up else "top",
                color="black",
                annotation_clip=False,
                clip_on=False,
                bbox=LABEL_BOX,
                gid=f"rule-label-{i}-{j}",
            )
    ax_map.set_xlim(-1, 1)
    ax_map.set_ylim(-1, 1)
    ax_map.set_aspect("equal")
    ax_map.grid(False)
    ax_map.set_xlabel(r"normalized error input $E_e = G_1 x_1$ (1)")
    ax_map.set_ylabel(r"normalized rate input $E_c = G_2 x_2$ (1)")
    ax_map.set_title(
        rf"{n} × {n} rules (dots: rule centres, firing $U_k$); dashed: switching line $E_e + E_c = 0$;"
        "\nthin lines: output levels; complement triangular sets, product, centre average",
        fontsize=9,
    )
    bar = fig.colorbar(image, ax=ax_map, shrink=0.9)
    bar.set_label("FSC output $u$ (normalized, 1)")

    diag = fuzzy.fsc(axis, axis, labels=controller.labels, levels=controller.output_levels)
    ax_cut.plot(2 * axis, diag, color="black", linewidth=1.6, label="FSC output on $E_e = E_c$", gid="fsc-diagonal")
    if controller.output_levels is None:
        # With linear levels a sliding-mode boundary layer would be clip(E_e + E_c); E10.
        ax_cut.plot(
            2 * axis,
            np.clip(2 * axis, -1.0, 1.0),
            color="#B00020",
            linestyle="--",
            linewidth=1.0,
            label=r"$\mathrm{clip}(E_e + E_c, -1, 1)$",
        )
    ax_cut.axvline(0.0, color="0.4", linewidth=0.8)
    ax_cut.set_xlabel("$E_e + E_c$ (1); distance across the switching line")
    ax_cut.set_ylabel("FSC output $u$ (normalized, 1)")
    ax_cut.set_title("section across the switching line ($E_e = E_c$)", fontsize=9)
    ax_cut.legend(loc="upper left")
    ax_cut.set_xlim(-2, 2)
    fig.get_layout_engine().set(wspace=0.06)
    set_title(fig, "Fuzzy Suction Controller surface", run)
    if contours is not None:
        # Labelled last: where a label fits depends on the laid-out figure.
        ax_map.clabel(
            contours, fmt="%.2g", fontsize=7, inline_spacing=2, manual=_contour_label_places(ax_map, contours)
        )
    return fig


def _contour_label_places(ax, contours) -> list[tuple[float, float]]:
    """One point per contour, in data coordinates, where its label covers no rule label.

    The output levels' contours run through the rule centres, so labels placed by matplotlib
    land on the rule labels. Each level's label goes instead to the point of its contour
    farthest from every rule label's box, rule centre, label already placed and the frame,
    measured in pixels of the laid-out figure.
    """
    ax.get_figure(root=True).draw_without_rendering()
    boxes = np.array(
        [
            text.get_bbox_patch().get_window_extent().extents
            for text in ax.texts
            if (text.get_gid() or "").startswith("rule-label")
        ]
    )
    dots = ax.transData.transform(np.concatenate([line.get_xydata() for line in ax.lines if line.get_marker() == "o"]))
    frame = ax.get_window_extent()
    places = []
    for segments in contours.allsegs:
        points = ax.transData.transform(np.concatenate(segments))
        x, y = points[:, :1], points[:, 1:]
        # Distance to each box: zero inside it, else to its nearest edge or corner.
        dx = np.maximum(np.maximum(boxes[:, 0] - x, x - boxes[:, 2]), 0.0)
        dy = np.maximum(np.maximum(boxes[:, 1] - y, y - boxes[:, 3]), 0.0)
        to_box = np.hypot(dx, dy).min(axis=1)
        to_dot = np.linalg.norm(points[:, None, :] - dots[None, :, :], axis=2).min(axis=1)
        to_frame = np.minimum.reduce([x - frame.x0, frame.x1 - x, y - frame.y0, frame.y1 - y])[:, 0]
        best = points[np.argmax(np.minimum.reduce([to_box, to_dot, to_frame]))]
        dots = np.vstack([dots, best])
        places.append(tuple(ax.transData.inverted().transform(best)))
    return places
