"""The fitness plot: best, mean and worst fitness per generation (the paper's Fig. 2),
drawn in a corner of the 3D viewport while `Scene.flap.show_plot` is on and the
scene's creature has a run (`run_summary.summary`).

The geometry (history rows -> polylines, axis ranges and ticks in pixels) is plain
Python, tested without a GPU; only `draw` touches `gpu` and `blf`. The draw handler is
added in register() and removed in unregister(), and never added in background mode,
where there is no GPU.
"""

import math
import traceback
from dataclasses import dataclass

import bpy

from .run_summary import RunSummary, summary

SERIES = (  # name, colour (RGBA): drawn in this order, so best ends on top
    ("worst", (0.90, 0.35, 0.30, 1.0)),
    ("mean", (0.95, 0.75, 0.25, 1.0)),
    ("best", (0.35, 0.85, 0.40, 1.0)),
)
LEGEND = ("best", "mean", "worst")  # the legend's order, left to right
BOX = (360, 220)  # the plot's box in pixels at UI scale 1
MARGIN = 12  # between the box and the viewport's edges
INSET = (54, 38, 12, 26)  # plotting area inside the box: left, bottom, right, top
FONT_SIZE = 10


@dataclass(frozen=True)
class Plot:
    """A plot in pixel coordinates. `rect` is the plotting area (left, bottom, right, top);
    `lines` maps each series to its points (generation order, non-finite values left out)."""

    rect: tuple[float, float, float, float]
    x_range: tuple[float, float]
    y_range: tuple[float, float]
    lines: dict
    x_ticks: list  # (pixel x, label)
    y_ticks: list  # (pixel y, label)


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def axis_range(values, *, whole: bool = False) -> tuple[float, float]:
    """The span of the values, widened when they are all equal (one row, constant fitness)."""
    low, high = min(values), max(values)
    if high - low <= 1e-12 * max(1.0, abs(high)):
        half = 1.0 if whole else max(abs(high) * 0.05, 1.0)
        return low - half, high + half
    if whole:
        return low, high
    pad = (high - low) * 0.05  # lines never run along the frame
    return low - pad, high + pad


def nice_ticks(low: float, high: float, count: int = 4, *, whole: bool = False) -> list[float]:
    """Round values from low to high, 1, 2 or 5 times a power of ten apart: the step nearest
    (by ratio) to a `count`-th of the span, so about 3 to 7 of them."""
    raw = (high - low) / max(count, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    step = min((multiple * power for multiple in (1, 2, 5, 10)), key=lambda step: abs(math.log(step / raw)))
    if whole:
        step = max(step, 1.0)
    first, last = math.ceil(low / step - 1e-9), math.floor(high / step + 1e-9)
    return [k * step for k in range(first, last + 1)]


def tick_label(value: float, step: float) -> str:
    """A tick's text: 250k, 1.5M, 0.25, 12."""
    for size, suffix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(step) >= size / 10 and abs(value) >= size:
            return f"{value / size:.{max(0, -math.floor(math.log10(step / size)))}f}{suffix}"
    digits = max(0, -math.floor(math.log10(step))) if step > 0 else 0
    text = f"{value:.{digits}f}"
    return "0" if text.strip("-0.") == "" else text


def plot_geometry(history, rect, series=tuple(name for name, _colour in SERIES), ticks: int = 4) -> Plot | None:
    """The plot of history rows (dicts with "generation" and the series' values) inside
    `rect` (left, bottom, right, top, in pixels); None when no row has a finite value.
    Non-finite values (a generation in which every creature died) are left out of their
    line, which joins the generations either side."""
    left, bottom, right, top = rect
    points = {name: [(row["generation"], row[name]) for row in history
                     if _finite(row.get("generation")) and _finite(row.get(name))] for name in series}
    xs = [x for line in points.values() for x, _y in line]
    ys = [y for line in points.values() for _x, y in line]
    if not xs:
        return None
    x0, x1 = axis_range(xs, whole=True)
    y0, y1 = axis_range(ys)

    def px(x):
        return min(max(left + (x - x0) / (x1 - x0) * (right - left), left), right)

    def py(y):
        return min(max(bottom + (y - y0) / (y1 - y0) * (top - bottom), bottom), top)

    x_values, y_values = nice_ticks(x0, x1, ticks, whole=True), nice_ticks(y0, y1, ticks)
    x_step = x_values[1] - x_values[0] if len(x_values) > 1 else 1.0
    y_step = y_values[1] - y_values[0] if len(y_values) > 1 else (y1 - y0)
    return Plot(rect=(left, bottom, right, top), x_range=(x0, x1), y_range=(y0, y1),
                lines={name: [(px(x), py(y)) for x, y in line] for name, line in points.items()},
                x_ticks=[(px(x), tick_label(x, x_step)) for x in x_values],
                y_ticks=[(py(y), tick_label(y, y_step)) for y in y_values])


def box_in_region(width: float, height: float, scale: float, right_inset: float = 0.0):
    """(box, plotting area), each (left, bottom, right, top), in the region's bottom right
    corner left of `right_inset` pixels (a sidebar drawn over the region); None if the region
    is too small for it."""
    box_width, box_height = BOX[0] * scale, BOX[1] * scale
    margin = MARGIN * scale
    right = width - right_inset - margin
    left = right - box_width
    if left < margin or box_height + 2 * margin > height:
        return None
    box = (left, margin, right, margin + box_height)
    inset_left, inset_bottom, inset_right, inset_top = (value * scale for value in INSET)
    area = (box[0] + inset_left, box[1] + inset_bottom, box[2] - inset_right, box[3] - inset_top)
    return box, area


def _sidebar_overlap(context) -> float:
    """Pixels of the region hidden under a sidebar drawn over it (Region Overlap)."""
    region = context.region
    for other in context.area.regions:
        if other.type == "UI" and other.width > 1 and region.x <= other.x < region.x + region.width:
            return region.x + region.width - other.x
    return 0.0


def draw(context) -> None:
    """Draw the plot into the region being drawn (a POST_PIXEL handler of the 3D viewport)."""
    settings = getattr(context.scene, "flap", None)
    if settings is None or not settings.show_plot or context.region is None:
        return
    run = summary(context)
    if run is None or not run.history:
        return
    scale = context.preferences.system.ui_scale
    placed = box_in_region(context.region.width, context.region.height, scale, _sidebar_overlap(context))
    if placed is None:
        return
    box, area = placed
    plot = plot_geometry(run.history, area)
    if plot is None:
        return
    _paint(plot, box, scale, run)


def _paint(plot: Plot, box, scale: float, run: RunSummary) -> None:
    import blf
    import gpu
    from gpu_extras.batch import batch_for_shader

    def shape(kind, points, colour, width=1.0):
        if kind == "TRIS":
            shader = gpu.shader.from_builtin("UNIFORM_COLOR")
        else:
            shader = gpu.shader.from_builtin("POLYLINE_UNIFORM_COLOR")
            shader.uniform_float("viewportSize", gpu.state.viewport_get()[2:])
            shader.uniform_float("lineWidth", width * scale)
        shader.uniform_float("color", colour)
        batch_for_shader(shader, kind, {"pos": [(x, y, 0.0) for x, y in points]}).draw(shader)

    def text(x, y, string, colour=(0.85, 0.85, 0.85, 1.0), align=0.0):
        blf.size(0, FONT_SIZE * scale)
        blf.color(0, *colour)
        blf.position(0, x - align * blf.dimensions(0, string)[0], y, 0)
        blf.draw(0, string)

    left, bottom, right, top = plot.rect
    gpu.state.blend_set("ALPHA")
    try:
        x0, y0, x1, y1 = box
        shape("TRIS", [(x0, y0), (x1, y0), (x1, y1), (x0, y0), (x1, y1), (x0, y1)], (0.08, 0.08, 0.08, 0.78))
        grey = (0.55, 0.55, 0.55, 1.0)
        tick = 4 * scale
        segments = [(left, top), (left, bottom), (left, bottom), (right, bottom)]
        for x, label in plot.x_ticks:
            segments += [(x, bottom), (x, bottom - tick)]
            text(x, bottom - tick - 11 * scale, label, align=0.5)
        for y, label in plot.y_ticks:
            segments += [(left, y), (left - tick, y)]
            text(left - tick - 3 * scale, y - 4 * scale, label, align=1.0)
        shape("LINES", segments, grey)
        text((left + right) / 2, y0 + 5 * scale, "generation", grey, align=0.5)
        blf.size(0, FONT_SIZE * scale)
        label_width = blf.dimensions(0, "fitness")[0]
        blf.enable(0, blf.ROTATION)
        try:
            blf.rotation(0, math.pi / 2)  # along the y axis, reading upwards
            text(x0 + 14 * scale, (bottom + top - label_width) / 2, "fitness", grey)
        finally:
            blf.rotation(0, 0.0)
            blf.disable(0, blf.ROTATION)
        for name, colour in SERIES:
            line = plot.lines.get(name, [])
            if len(line) > 1:
                shape("LINE_STRIP", line, colour, 1.5)
            if line:  # the newest generation marked, so a single row shows too
                x, y = line[-1]
                r = 2.5 * scale
                shape("TRIS", [(x - r, y - r), (x + r, y - r), (x + r, y + r),
                               (x - r, y - r), (x + r, y + r), (x - r, y + r)], colour)
        legend_x, legend_y = left, y1 - 16 * scale
        for name, colour in sorted(SERIES, key=lambda item: LEGEND.index(item[0])):
            shape("LINES", [(legend_x, legend_y + 4 * scale), (legend_x + 12 * scale, legend_y + 4 * scale)],
                  colour, 2.0)
            text(legend_x + 16 * scale, legend_y, name, colour)
            blf.size(0, FONT_SIZE * scale)
            legend_x += 16 * scale + blf.dimensions(0, name)[0] + 12 * scale
        text(x1 - 8 * scale, legend_y, f"{run.generation} / {run.generations}", grey, align=1.0)
    finally:
        gpu.state.blend_set("NONE")


_handle = None
_reported: set = set()


def _draw_handler() -> None:
    """The registered callback: a failure is printed once, not on every redraw."""
    try:
        draw(bpy.context)
    except Exception:  # a draw callback's exception would be printed at every redraw
        report = traceback.format_exc()
        if report not in _reported:
            _reported.add(report)
            print(f"Flap: the fitness plot could not be drawn:\n{report}", flush=True)


def register() -> None:
    global _handle
    if bpy.app.background or _handle is not None:  # no GPU in background mode
        return
    _handle = bpy.types.SpaceView3D.draw_handler_add(_draw_handler, (), "WINDOW", "POST_PIXEL")


def unregister() -> None:
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None
    _reported.clear()
