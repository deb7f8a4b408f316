"""The viewport's fitness plot: its geometry (plain Python, no GPU) and its handler's
life in background mode, where there is no GPU to draw with."""

import importlib
import math

import bpy
import pytest

RECT = (100.0, 50.0, 400.0, 250.0)  # left, bottom, right, top


@pytest.fixture(autouse=True)
def plot(extension_module):
    global fitness_plot
    fitness_plot = importlib.import_module(f"{extension_module}.panels.fitness_plot")
    return fitness_plot


def history(rows):
    return [{"generation": g, "best": b, "mean": m, "worst": w} for g, (b, m, w) in enumerate(rows)]


def climbing(count=40):
    return history([(300 + 50 * g + 10 * math.sin(g), 150 + 20 * g, -200 + 5 * g * (-1) ** g)
                    for g in range(count)])


def inside(point, rect=RECT):
    x, y = point
    return rect[0] <= x <= rect[2] and rect[1] <= y <= rect[3]


def test_every_point_is_inside_the_rectangle_in_generation_order():
    geometry = fitness_plot.plot_geometry(climbing(), RECT)
    assert set(geometry.lines) == {"best", "mean", "worst"}
    for name, line in geometry.lines.items():
        assert len(line) == 40, name
        assert all(inside(point) for point in line), name
        xs = [x for x, _y in line]
        assert all(a < b for a, b in zip(xs, xs[1:])), name
    assert geometry.lines["best"][0][0] == RECT[0] and geometry.lines["best"][-1][0] == RECT[2]


def test_best_mean_worst_keep_their_order_on_screen():
    geometry = fitness_plot.plot_geometry(climbing(), RECT)
    for best, mean, worst in zip(geometry.lines["best"], geometry.lines["mean"], geometry.lines["worst"]):
        assert best[0] == mean[0] == worst[0]
        assert best[1] >= mean[1] >= worst[1]
    # the extremes lie inside the frame, not on it (a 5% margin)
    ys = [y for line in geometry.lines.values() for _x, y in line]
    assert RECT[1] < min(ys) and max(ys) < RECT[3]


def test_the_fitness_scale_is_linear():
    rows = history([(10.0, 5.0, 0.0), (20.0, 10.0, 0.0)])
    geometry = fitness_plot.plot_geometry(rows, RECT)
    (_x0, b0), (_x1, b1) = geometry.lines["best"]
    (_x, m0), (_x, m1) = geometry.lines["mean"]
    (_x, w0), _ = geometry.lines["worst"]
    assert (b1 - w0) == pytest.approx(2 * (m1 - w0)) and (b0 - w0) == pytest.approx(m1 - w0)
    assert (m0 - w0) == pytest.approx((b1 - w0) / 4)


def test_non_finite_values_are_left_out_of_their_line_only():
    rows = climbing(10)
    rows[3]["worst"] = -math.inf  # every creature of the generation died but some
    rows[4].update(mean=math.nan, worst=math.nan)  # every creature died
    rows[5]["best"] = math.inf
    rows[6]["generation"] = math.nan
    geometry = fitness_plot.plot_geometry(rows, RECT)
    assert len(geometry.lines["best"]) == 8 and len(geometry.lines["mean"]) == 8
    assert len(geometry.lines["worst"]) == 7
    for line in geometry.lines.values():
        assert all(inside(point) and all(math.isfinite(v) for v in point) for point in line)
    assert geometry.x_range == (0, 9)


def test_one_row_and_constant_values_are_drawn_inside():
    for rows in (history([(120.0, 80.0, 10.0)]), history([(42.0, 42.0, 42.0)] * 5), history([(0.0, 0.0, 0.0)])):
        geometry = fitness_plot.plot_geometry(rows, RECT)
        points = [point for line in geometry.lines.values() for point in line]
        assert points and all(inside(point) for point in points)
        assert geometry.x_range[0] < geometry.x_range[1] and geometry.y_range[0] < geometry.y_range[1]
        assert geometry.x_ticks and geometry.y_ticks
    one = fitness_plot.plot_geometry(history([(42.0, 42.0, 42.0)]), RECT)
    assert one.lines["best"] == [((RECT[0] + RECT[2]) / 2, (RECT[1] + RECT[3]) / 2)]


def test_nothing_to_draw_without_a_finite_value():
    assert fitness_plot.plot_geometry([], RECT) is None
    assert fitness_plot.plot_geometry(history([(math.nan, -math.inf, math.nan)]), RECT) is None


def test_ticks_are_round_values_inside_the_axes():
    geometry = fitness_plot.plot_geometry(climbing(120), RECT)
    for ticks, low, high in ((geometry.x_ticks, RECT[0], RECT[2]), (geometry.y_ticks, RECT[1], RECT[3])):
        positions = [position for position, _label in ticks]
        assert 2 <= len(ticks) <= 8
        assert all(low <= p <= high for p in positions)
        assert all(a < b for a, b in zip(positions, positions[1:]))
    assert [label for _x, label in geometry.x_ticks] == ["0", "20", "40", "60", "80", "100"]
    assert [label for _y, label in geometry.y_ticks] == ["0", "2k", "4k", "6k"]  # fitness -1147 to 6598


def test_tick_values_and_labels():
    assert fitness_plot.nice_ticks(0, 10, 4) == [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]
    assert fitness_plot.nice_ticks(-0.5, 1.5, 4, whole=True) == [0.0, 1.0]
    assert fitness_plot.nice_ticks(13, 987, 4) == [200.0, 400.0, 600.0, 800.0]
    assert [fitness_plot.tick_label(v, 50_000) for v in (0.0, 250_000.0, -100_000.0)] == ["0", "250k", "-100k"]
    assert fitness_plot.tick_label(1_500_000.0, 500_000) == "1.5M"
    assert fitness_plot.tick_label(0.25, 0.05) == "0.25"
    assert fitness_plot.tick_label(-0.0, 0.5) == "0"


def test_the_box_sits_in_the_bottom_right_left_of_a_sidebar_over_the_viewport():
    box, area = fitness_plot.box_in_region(1200, 800, 1.0)
    assert box[2] == 1200 - fitness_plot.MARGIN and box[1] == fitness_plot.MARGIN
    assert box[0] < area[0] < area[2] < box[2] and box[1] < area[1] < area[3] < box[3]
    shifted, _area = fitness_plot.box_in_region(1200, 800, 1.0, right_inset=300)
    assert shifted[2] == 1200 - 300 - fitness_plot.MARGIN
    big, _area = fitness_plot.box_in_region(2400, 1600, 2.0)
    assert big[2] - big[0] == 2 * (box[2] - box[0])
    assert fitness_plot.box_in_region(300, 800, 1.0) is None  # too narrow for it
    assert fitness_plot.box_in_region(1200, 200, 1.0) is None


def test_show_plot_is_on_by_default_with_a_tooltip():
    prop = bpy.types.Scene.bl_rna.properties["flap"].fixed_type.properties["show_plot"]
    assert prop.default is True and "fitness" in prop.description
    assert bpy.context.scene.flap.show_plot is True


def test_no_draw_handler_in_background_mode_and_drawing_is_harmless_there(capfd):
    assert bpy.app.background
    assert fitness_plot._handle is None
    bpy.ops.flap.add_creature()
    fitness_plot._draw_handler()  # no region to draw in: nothing happens, nothing is printed
    fitness_plot.draw(bpy.context)
    assert "fitness plot" not in capfd.readouterr().out
