"""Robot and object models: a name registry, file checks, and the Drake scene they go into.

Modules: registry (built-in names, the models directory, shared file checks), packages
(package:// URI lookup), description_intake (the copy of a description Drake can parse), robots
(RobotModel, resolve_robot), objects (ObjectModel, resolve_object, the object's inertia), scene
(Scene, build_scene). Every name below is importable as ``from sipcc_drake.models import X``.
"""

from sipcc_drake.models.description_intake import PreparedDescription, prepare_description
from sipcc_drake.models.objects import (
    COM_BOX_MARGIN,
    DEFAULT_FRICTION,
    INERTIA_CACHE_VERSION,
    ObjectModel,
    central_inertia,
    resolve_object,
    spatial_inertia,
)
from sipcc_drake.models.packages import PackageResolver, package_paths_of, parse_package_path
from sipcc_drake.models.registry import (
    MESH_SUFFIXES,
    OBJECT_DESCRIPTION_SUFFIXES,
    OBJECTS,
    ROBOT_SUFFIXES,
    ROBOTS,
    models_dir,
)
from sipcc_drake.models.robots import Coupling, RobotModel, resolve_robot
from sipcc_drake.models.scene import (
    BASE_ANGLE_LIMIT,
    BASE_PITCH_MARGIN,
    FLOATING_JOINT_NAME,
    FLOATING_Q_NAMES,
    GRAVITY_W,
    ContactLink,
    Scene,
    build_scene,
)

__all__ = [
    "BASE_ANGLE_LIMIT",
    "BASE_PITCH_MARGIN",
    "COM_BOX_MARGIN",
    "DEFAULT_FRICTION",
    "FLOATING_JOINT_NAME",
    "FLOATING_Q_NAMES",
    "GRAVITY_W",
    "INERTIA_CACHE_VERSION",
    "MESH_SUFFIXES",
    "OBJECTS",
    "OBJECT_DESCRIPTION_SUFFIXES",
    "ROBOTS",
    "ROBOT_SUFFIXES",
    "ContactLink",
    "Coupling",
    "ObjectModel",
    "PackageResolver",
    "PreparedDescription",
    "RobotModel",
    "Scene",
    "build_scene",
    "central_inertia",
    "models_dir",
    "package_paths_of",
    "parse_package_path",
    "prepare_description",
    "resolve_object",
    "resolve_robot",
    "spatial_inertia",
]
