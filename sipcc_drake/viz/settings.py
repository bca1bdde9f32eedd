"""How a grasp is drawn: sizes, colours, force scale and animation timing."""

from __future__ import annotations

from dataclasses import dataclass

from sipcc_drake.errors import InputError
from sipcc_drake.validation import check_fields

RGBA = tuple[float, float, float, float]


@dataclass(frozen=True)
class ViewerSettings:
    """Drawing settings of GraspViewer and write_result_html (SI units).

    force_scale: arrow length per newton of force, m/N. None: fitted once, at the first frame
        drawn with forces (write_result_html: the final frame), so that its largest force is drawn
        40 % as long as the object's largest bounding-box extent; the label states the scale.
    carrying_threshold: an index point carries force when its normal force exceeds this, N.
    point_radius: radius of the sphere drawn at each index point, m. None: 2 % of the
        object's largest extent.
    shaft_radius: radius of a force arrow's shaft, m (the head is 2.2 times wider and 5 shaft
        diameters long, shortened for short arrows). None: 0.9 % of the object's largest extent.
    min_arrow_length: forces drawn shorter than this are not drawn, m.
    seconds_per_frame: time between two frames (outer iterations) of a recording, s.
    text_height: capital-letter height of the 3D metrics label, m. None: 2.5 % of the view's
        height at the camera target.
    object_rgba, carrying_rgba, idle_rgba, guard_rgba, normal_force_rgba, friction_force_rgba,
        text_rgba: colours (red, green, blue, alpha in [0, 1]); normal forces orange and friction
        forces red as in the paper's Fig. 1; guard points small and grey; the object
        semi-transparent so arrows inside it show.
    robot_rgba: overrides the robot's own visual colours when given.
    """

    force_scale: float | None = None
    carrying_threshold: float = 1e-6
    point_radius: float | None = None
    shaft_radius: float | None = None
    min_arrow_length: float = 1e-4
    seconds_per_frame: float = 0.5
    text_height: float | None = None
    object_rgba: RGBA = (0.55, 0.7, 0.95, 0.35)
    carrying_rgba: RGBA = (0.1, 0.75, 0.2, 1.0)
    idle_rgba: RGBA = (0.2, 0.35, 0.9, 1.0)
    guard_rgba: RGBA = (0.5, 0.5, 0.5, 1.0)
    normal_force_rgba: RGBA = (1.0, 0.55, 0.0, 1.0)
    friction_force_rgba: RGBA = (0.9, 0.05, 0.05, 1.0)
    text_rgba: RGBA = (0.1, 0.1, 0.1, 1.0)
    robot_rgba: RGBA | None = None

    def __post_init__(self) -> None:
        check_fields(self, positive=("force_scale", "point_radius", "shaft_radius", "seconds_per_frame",
                                     "text_height"),
                     non_negative=("carrying_threshold", "min_arrow_length"))
        for name in ("object_rgba", "carrying_rgba", "idle_rgba", "guard_rgba", "normal_force_rgba",
                     "friction_force_rgba", "text_rgba", "robot_rgba"):
            rgba = getattr(self, name)
            if rgba is not None and not (len(rgba) == 4 and all(0.0 <= float(c) <= 1.0 for c in rgba)):
                raise InputError(f"ViewerSettings.{name}: expected 4 numbers in [0, 1], got {rgba!r}")
