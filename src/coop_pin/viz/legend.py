"""The on-page legend of an exported playback: what each colour and shape in the scene means."""

from __future__ import annotations

from html import escape

from coop_pin.viz.scene import SceneStyle

LEGEND_STYLE = ("position:absolute;left:12px;bottom:12px;padding:8px 12px;background:rgba(255,255,255,0.85);"
                "border-radius:6px;font:13px/1.5 sans-serif;color:#222;pointer-events:none")


def legend_html(style: SceneStyle, object_name: str, wrenches: bool, internal: bool, ghosts: bool) -> str:
    """A ``<div id="coop-pin-legend">`` listing the drawn items, each with its colour.

    Parameters
    ----------
    style : SceneStyle
        Colours and the arrow scale (m/N) of the scene.
    object_name : str
        What the object box is called (e.g. the scenario name).
    wrenches, internal, ghosts : bool
        Whether total-force arrows, internal-force arrows and desired-pose ghosts are drawn.
    """
    rows = [(style.object_color, "solid", f"object ({escape(object_name)})")]
    per_newton = f"{style.force_scale * 100:g} cm per N"
    if wrenches:
        rows.append((style.total_color, "solid", f"force on each end effector, h<sub>i</sub> ({per_newton})"))
    if internal:
        rows.append((style.internal_color, "solid", f"internal part of it, Ker(G) ({per_newton})"))
    if ghosts:
        rows.append((style.ghost_color, "outline", "desired object pose (outlined ghost)"))
    items = "".join(f'<div>{_swatch(color, kind)} {label}</div>' for color, kind, label in rows)
    return f'<div id="coop-pin-legend" style="{LEGEND_STYLE}">{items}</div>'


def _swatch(color: int, kind: str) -> str:
    fill = f"#{color:06x}"
    css = f"border:2px solid {fill};background:" + ("transparent" if kind == "outline" else fill)
    return f'<span style="display:inline-block;width:12px;height:12px;vertical-align:-1px;{css}"></span>'
