"""Geometry: mesh I/O, object point clouds, link signed distance fields, robot-object distances."""

from sipcc_drake.geometry.cache import default_cache_dir
from sipcc_drake.geometry.cloud_grid import CloudGrid
from sipcc_drake.geometry.contact_meshes import contact_mesh_file
from sipcc_drake.geometry.link_kinematics import LinkKinematics
from sipcc_drake.geometry.mesh_io import SUPPORTED_SUFFIXES, check_mesh, load_mesh, mesh_digest
from sipcc_drake.geometry.plant_links import CollisionMeshLink, collision_mesh_links
from sipcc_drake.geometry.point_cloud import ObjectPointCloud, load_point_cloud, sample_point_cloud
from sipcc_drake.geometry.recent import RecentResults
from sipcc_drake.geometry.robot_distance import RobotObjectDistance
from sipcc_drake.geometry.sdf import (
    SignedDistanceField,
    default_margin,
    load_signed_distance_field,
)
from sipcc_drake.geometry.sdf_budget import SdfBudget, link_resolutions
from sipcc_drake.geometry.sdf_set import SignedDistanceFieldSet

__all__ = [
    "SUPPORTED_SUFFIXES",
    "CloudGrid",
    "CollisionMeshLink",
    "LinkKinematics",
    "ObjectPointCloud",
    "RecentResults",
    "RobotObjectDistance",
    "SdfBudget",
    "SignedDistanceField",
    "SignedDistanceFieldSet",
    "check_mesh",
    "collision_mesh_links",
    "contact_mesh_file",
    "default_cache_dir",
    "default_margin",
    "link_resolutions",
    "load_mesh",
    "load_point_cloud",
    "load_signed_distance_field",
    "mesh_digest",
    "sample_point_cloud",
]
