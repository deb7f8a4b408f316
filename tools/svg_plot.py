"""Line charts as SVG text, with nothing but the standard library.

The documentation's figures are drawn with this, so regenerating them needs no
plotting package (and none can creep into the extension). A chart has series (lines,
dashed lines or markers), optional dashed reference lines across it, a linear or a
log y axis, and optionally equal metres per pixel on both axes.
"""

import math
from dataclasses import dataclass, field
from html import escape

COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")


@dataclass
class Series:
    label: str
    x: list
    y: list
    colour: str | None = None
    marker: bool | str = False  # a mark per point (few points): True or "circle", "square"; else a line
    dash: bool = False  # a dashed line


@dataclass
class Chart:
    title: str
    x_label: str
    y_label: str
    series: list = field(default_factory=list)
    width: int = 640
    height: int = 360
    equal_axes: bool = False  # same metres per pixel on both axes (flight paths)
    log_y: bool = False  # y on a log scale; values <= 0 are left out
    references: list = field(default_factory=list)  # (y, label): dashed lines across the chart

    def add(self, label, x, y, marker=False, colour=None, dash=False) -> "Chart":
        """A series; an empty label keeps it out of the legend (e.g. a group's second line)."""
        colour = colour or COLOURS[len(self.series) % len(COLOURS)]
        self.series.append(Series(label, list(x), list(y), colour, marker, dash))
        return self

    def reference(self, y: float, label: str = "") -> "Chart":
        self.references.append((y, label))
        return self

    def _y(self, value: float) -> float:
        """A value as the axis measures it (its log10 on a log axis; nan where it has none)."""
        if not self.log_y:
            return value
        return math.log10(value) if value > 0 and math.isfinite(value) else math.nan

    def svg(self) -> str:
        left, right, top, bottom = 70, 20, 36, 48
        plot_w, plot_h = self.width - left - right, self.height - top - bottom
        xs = [v for s in self.series for v in s.x if math.isfinite(v)]
        ys = [v for v in (self._y(v) for s in self.series for v in s.y) if math.isfinite(v)]
        ys += [v for v in (self._y(y) for y, _ in self.references) if math.isfinite(v)]
        x0, x1 = _span(xs)
        y0, y1 = _span(ys)
        if self.equal_axes:
            scale = max((x1 - x0) / plot_w, (y1 - y0) / plot_h)
            cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
            x0, x1 = cx - scale * plot_w / 2, cx + scale * plot_w / 2
            y0, y1 = cy - scale * plot_h / 2, cy + scale * plot_h / 2

        def px(x):
            return left + (x - x0) / (x1 - x0) * plot_w

        def py(y):
            return top + plot_h - (y - y0) / (y1 - y0) * plot_h

        out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{self.width}" height="{self.height}" '
               f'font-family="sans-serif" font-size="12">',
               f'<rect width="{self.width}" height="{self.height}" fill="white"/>',
               f'<text x="{self.width / 2}" y="20" text-anchor="middle" font-size="14">{escape(self.title)}</text>',
               f'<rect x="{left}" y="{top}" width="{plot_w}" height="{plot_h}" fill="none" stroke="#444"/>']
        for value in _ticks(x0, x1):
            out.append(f'<line x1="{px(value):.1f}" y1="{top + plot_h}" x2="{px(value):.1f}" '
                       f'y2="{top + plot_h + 4}" stroke="#444"/>')
            out.append(f'<text x="{px(value):.1f}" y="{top + plot_h + 17}" text-anchor="middle">'
                       f'{_label(value)}</text>')
        for value in _log_ticks(y0, y1) if self.log_y else _ticks(y0, y1):
            out.append(f'<line x1="{left}" y1="{py(value):.1f}" x2="{left + plot_w}" y2="{py(value):.1f}" '
                       f'stroke="#ddd"/>')
            shown = 10 ** value if self.log_y else value
            out.append(f'<text x="{left - 6}" y="{py(value) + 4:.1f}" text-anchor="end">{_label(shown)}</text>')
        for y, label in self.references:
            at = self._y(y)
            if math.isfinite(at):
                out.append(f'<line x1="{left}" y1="{py(at):.1f}" x2="{left + plot_w}" y2="{py(at):.1f}" '
                           f'stroke="#888" stroke-dasharray="6 4"/>')
                out.append(f'<text x="{left + plot_w - 4}" y="{py(at) - 4:.1f}" text-anchor="end" '
                           f'fill="#555">{escape(label)}</text>')
        out.append(f'<text x="{left + plot_w / 2}" y="{self.height - 8}" text-anchor="middle">'
                   f'{escape(self.x_label)}</text>')
        out.append(f'<text x="16" y="{top + plot_h / 2}" text-anchor="middle" '
                   f'transform="rotate(-90 16 {top + plot_h / 2})">{escape(self.y_label)}</text>')
        for series in sorted(self.series, key=lambda s: bool(s.marker)):  # marks over the lines
            points = [(px(x), py(self._y(y))) for x, y in zip(series.x, series.y)
                      if math.isfinite(x) and math.isfinite(self._y(y))]
            if series.marker:
                out += [_mark(series, x, y) for x, y in points]
            elif points:
                out.append(_line(series, " ".join(f"{x:.1f},{y:.1f}" for x, y in points)))
        labelled = [series for series in self.series if series.label]
        if labelled:  # on a pale box, so the lines under it do not hide it
            width = 40 + 7 * max(len(series.label) for series in labelled)
            out.append(f'<rect x="{left + 4}" y="{top + 4}" width="{width}" height="{16 * len(labelled) + 4}" '
                       f'fill="white" fill-opacity="0.85" stroke="#ccc"/>')
        for index, series in enumerate(labelled):
            legend_y = top + 14 + 16 * index
            out.append(_mark(series, left + 17, legend_y - 4) if series.marker
                       else _line(series, f"{left + 10},{legend_y - 4} {left + 26},{legend_y - 4}"))
            out.append(f'<text x="{left + 32}" y="{legend_y}">{escape(series.label)}</text>')
        out.append("</svg>")
        return "\n".join(out) + "\n"


def _mark(series: Series, x: float, y: float) -> str:
    if series.marker == "square":
        return f'<rect x="{x - 5:.1f}" y="{y - 5:.1f}" width="10" height="10" fill="{series.colour}"/>'
    return f'<circle cx="{x:.1f}" cy="{y:.1f}" r="5" fill="{series.colour}"/>'


def _line(series: Series, points: str) -> str:
    dash = ' stroke-dasharray="5 3"' if series.dash else ""
    return f'<polyline points="{points}" fill="none" stroke="{series.colour}" stroke-width="1.3"{dash}/>'


def _span(values) -> tuple[float, float]:
    if not values:
        return 0.0, 1.0
    low, high = min(values), max(values)
    if high - low < 1e-12:
        return low - 1.0, high + 1.0
    pad = 0.03 * (high - low)
    return low - pad, high + pad


def _ticks(low: float, high: float, count: int = 6) -> list[float]:
    """Round numbers between low and high, about `count` of them."""
    raw = (high - low) / count
    magnitude = 10 ** math.floor(math.log10(raw))
    step = next(m * magnitude for m in (1, 2, 5, 10) if m * magnitude >= raw)
    first = math.ceil(low / step) * step
    return [first + i * step for i in range(int((high - first) / step) + 1)]


def _log_ticks(low: float, high: float) -> list[float]:
    """Whole powers of ten between two log10 values (their exponents); steps of more than
    one decade when the span is wide; `_ticks` inside a single decade."""
    first, last = math.ceil(low - 1e-9), math.floor(high + 1e-9)
    if last < first:
        return _ticks(low, high)
    step = max(1, math.ceil((last - first + 1) / 8))
    return [float(k) for k in range(first, last + 1, step)]


def _label(value: float) -> str:
    if abs(value) >= 1e6:
        return f"{value / 1e6:g}M"
    if abs(value) >= 10000:
        return f"{value / 1000:.0f}k"
    return f"{value:g}" if abs(value - round(value)) > 1e-9 else f"{round(value)}"
