"""The models package's public names: every name sipcc_drake.models had as one module is there."""

import sipcc_drake.models as models

#: The public names of sipcc_drake/models.py before it became a package (issue 14).
NAMES_OF_THE_MODULE = {
    "BASE_ANGLE_LIMIT", "BASE_PITCH_MARGIN", "COM_BOX_MARGIN", "DEFAULT_FRICTION", "FLOATING_JOINT_NAME",
    "FLOATING_Q_NAMES", "GRAVITY_W", "INERTIA_CACHE_VERSION", "MESH_SUFFIXES", "OBJECTS",
    "OBJECT_DESCRIPTION_SUFFIXES", "ROBOTS", "ROBOT_SUFFIXES", "ContactLink", "Coupling", "ObjectModel",
    "RobotModel", "Scene", "build_scene", "models_dir", "resolve_object", "resolve_robot",
}


def test_every_exported_name_imports():
    """Every name in sipcc_drake.models.__all__ exists on the package."""
    for name in models.__all__:
        assert getattr(models, name) is not None, name


def test_the_module_names_are_still_exported():
    """``from sipcc_drake.models import X`` works for every public name of the former module."""
    assert NAMES_OF_THE_MODULE <= set(models.__all__)


def test_models_dir_is_the_repository_models_folder(monkeypatch):
    """Without $SIPCC_DRAKE_MODELS the built-in models are the repository's models/ folder."""
    monkeypatch.delenv("SIPCC_DRAKE_MODELS", raising=False)
    assert (models.models_dir() / models.ROBOTS["gripper"]).is_file()
