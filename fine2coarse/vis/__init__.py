"""Drawing: every picture of the toolkit and the course, one concept per module.

    style             colours, the one point-cloud and cuboid-edge style, VTK-safe text
    camera            the one camera: front-right-top, +y up (`y_up`)
    images            matplotlib figures that display themselves; PNG bytes of figures and plotters
    scene             PyVista plotters, cuboids, point clouds, hand-made cuboid sets (`cuboid_plotter`, `box_set`)
    compare           methods side by side on one shape (`methods_plotter`)
    sliders           ipywidgets controls, `SliderPanel` (redraw on every change), `LiveScene` (one live 3D view)
    target_functions  Γ(φ) curves, the count table and the slider explorer
    training          `TrainingMonitor`, a live picture of a training run

Task-specific layouts live beside their task (`fine2coarse.downstream.pictures`, `fine2coarse.data.views`) and draw
with these helpers. matplotlib, pyvista, imageio and ipywidgets are imported inside the functions, so
``import fine2coarse.vis`` works without them.

    >>> from fine2coarse import vis
    >>> fig = vis.plot_schedules(128, 7, 1000)              # the four target functions Gamma(phi)
    >>> vis.schedule_explorer()                              # sliders kappa_max, kappa_min, kind, epochs
    >>> vis.cuboid_plotter(cuboid_set, points=xyz).show()    # cuboids coloured by global index
    >>> png = vis.plotter_png(vis.cuboid_plotter(cuboid_set))  # the same, rendered off screen to PNG bytes

3D views: ``Plotter.show()`` uses whatever PyVista backend the environment selects (trame in an interactive
JupyterLab with ``pyvista[jupyter]``, ``static`` PNGs when ``PYVISTA_JUPYTER_BACKEND=static`` as in the tests).
``live_scene(draw, **controls)`` keeps one plotter whose actors follow the controls: live under trame, PNGs otherwise.
"""

from fine2coarse.vis.camera import Y_UP_CAMERA, Z_UP_CAMERA, camera_for, y_up
from fine2coarse.vis.compare import methods_plotter
from fine2coarse.vis.images import figure_png, new_figure, plotter_png, save_png, to_png
from fine2coarse.vis.scene import (
    add_cuboid_edges,
    add_cuboids,
    add_points,
    axis_angle,
    box_set,
    cuboid_plotter,
    new_plotter,
)
from fine2coarse.vis.sliders import (
    LiveScene,
    SliderPanel,
    dropdown,
    float_slider,
    int_slider,
    live_backend,
    live_scene,
    slider_panel,
)
from fine2coarse.vis.style import (
    EDGE_STYLE,
    PALETTE,
    POINT_COLOR,
    POINT_SIZE,
    POINT_STYLE,
    SINGLE,
    palette,
    vtk_text,
)
from fine2coarse.vis.target_functions import (
    KIND_COLORS,
    PAPER_KINDS,
    ScheduleExplorer,
    count_table_html,
    plot_schedules,
    schedule_curves,
    schedule_explorer,
)
from fine2coarse.vis.training import TrainingMonitor

__all__ = [
    "Y_UP_CAMERA", "Z_UP_CAMERA", "camera_for", "y_up", "methods_plotter",
    "figure_png", "new_figure", "plotter_png", "save_png", "to_png",
    "add_cuboid_edges", "add_cuboids", "add_points", "axis_angle", "box_set", "cuboid_plotter", "new_plotter",
    "LiveScene", "SliderPanel", "dropdown", "float_slider", "int_slider", "live_backend", "live_scene", "slider_panel",
    "EDGE_STYLE", "PALETTE", "POINT_COLOR", "POINT_SIZE", "POINT_STYLE", "SINGLE", "palette", "vtk_text",
    "KIND_COLORS", "PAPER_KINDS", "ScheduleExplorer", "count_table_html", "plot_schedules", "schedule_curves",
    "schedule_explorer", "TrainingMonitor",
]
