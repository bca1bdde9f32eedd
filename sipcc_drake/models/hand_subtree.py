"""A hand cut out of a whole-robot URDF: the subtree below one link (a hand description's root_link).

``cut_to_subtree(robot, root_link)`` writes a URDF that keeps the link ``root_link`` and every link
below it (through joints of any type), with the joints among them, and drops the rest of the robot
(the arm, the torso, the legs): the hand then floats on the grasp's free base as a hand of its own.
The description file itself is never edited; the cut copy goes to the cache directory, named by
the source's content and the root link.

In the copy: relative mesh filenames are made absolute (the copy lives elsewhere); ``package://``
URIs are kept as they are (resolved as for the source, models.robots); ``<mimic>`` elements and
``<transmission>`` elements naming a joint that is cut away are dropped with a warning; collision
filter group members naming a cut link are dropped. SDFormat files are not cut (ModelError).
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import xml.etree.ElementTree as ET
from pathlib import Path

from sipcc_drake.errors import InputError, ModelError
from sipcc_drake.models.registry import local_tag, parse_xml
from sipcc_drake.models.robots import RobotModel, resolve_robot

logger = logging.getLogger(__name__)


def _bare(tag: str) -> str:
    """A tag without a namespace prefix ("drake:member" -> "member")."""
    return tag.rsplit(":", 1)[-1]


def subtree_links(root: ET.Element, root_link: str) -> tuple[set[str], set[str]]:
    """(link names, joint names) of ``root_link`` and everything below it in a URDF's <robot>."""
    children: dict[str, list[tuple[str, str]]] = {}
    for joint in root:
        if local_tag(joint.tag) != "joint":
            continue
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue
        children.setdefault(parent.get("link", ""), []).append((joint.get("name", ""), child.get("link", "")))
    links, joints, todo = {root_link}, set(), [root_link]
    while todo:
        for joint, child in children.get(todo.pop(), []):
            if child not in links:
                links.add(child)
                joints.add(joint)
                todo.append(child)
    return links, joints


def hand_root_link(path: Path) -> str | None:
    """The link a hand inside a whole robot hangs from, or None when the robot is the hand.

    The lowest common ancestor of the URDF's leaf links that have collision geometry (the
    fingertips): for an arm with a hand (the Panda), the hand's root; for a hand, or a body
    whose limbs all end in collision geometry (a humanoid), the root itself (then None).
    """
    root = parse_xml(path)
    if local_tag(root.tag) != "robot":
        return None
    parent: dict[str, str] = {}
    for joint in root:
        up, down = joint.find("parent"), joint.find("child")
        if local_tag(joint.tag) == "joint" and up is not None and down is not None:
            parent[down.get("link", "")] = up.get("link", "")
    links = [link for link in root if local_tag(link.tag) == "link"]
    has_children = set(parent.values())
    tips = [link.get("name", "") for link in links
            if link.get("name") not in has_children and any(local_tag(c.tag) == "collision" for c in link)]
    if len(tips) < 2:
        return None

    def chain(name: str) -> list[str]:  # from the link up to the root
        out = [name]
        while out[-1] in parent and len(out) <= len(links):
            out.append(parent[out[-1]])
        return out

    chains = [chain(t)[::-1] for t in tips]  # root first
    common = None
    for names in zip(*chains):
        if len(set(names)) != 1:
            break
        common = names[0]
    if common is None or common == chains[0][0]:
        return None
    return common


def cut_urdf(path: Path, root_link: str, where: str = "root_link") -> ET.ElementTree:
    """The URDF at path with only root_link's subtree kept (see the module docstring).

    InputError naming ``where`` when root_link is not a link of the file.
    """
    root = parse_xml(path)
    if local_tag(root.tag) != "robot":
        raise ModelError(f"robot description {str(path)!r}: root_link needs a URDF (<robot>), "
                         f"got <{local_tag(root.tag)}>")
    all_links = [link.get("name", "") for link in root if local_tag(link.tag) == "link"]
    if root_link not in all_links:
        shown = ", ".join(sorted(all_links)[:40]) + (" ..." if len(all_links) > 40 else "")
        raise InputError(f"{where} {root_link!r} is not a link of {str(path)!r}; its links: {shown}")
    links, joints = subtree_links(root, root_link)
    base = path.resolve().parent
    for element in list(root):
        tag = local_tag(element.tag)
        if tag == "link" and element.get("name") not in links:
            root.remove(element)
        elif tag == "joint" and element.get("name") not in joints:
            root.remove(element)
        elif tag == "transmission":
            named = {j.get("name") for j in element.iter() if local_tag(j.tag) == "joint"}
            if named - joints:
                logger.warning("%s: transmission %r dropped: it names joints cut away with the rest of the "
                               "robot (%s)", path.name, element.get("name"), sorted(named - joints))
                root.remove(element)
        elif _bare(tag) == "collision_filter_group":
            for member in list(element):
                if _bare(local_tag(member.tag)) == "member" and member.get("link") not in links:
                    element.remove(member)
    # a filter group left without members is dropped (Drake refuses an empty one), and with it
    # every reference to it from the groups that are kept
    groups = [e for e in root if _bare(local_tag(e.tag)) == "collision_filter_group"]
    empty = {g.get("name") for g in groups
             if not any(_bare(local_tag(m.tag)) == "member" for m in g)}
    for group in groups:
        if group.get("name") in empty:
            root.remove(group)
            continue
        for ref in list(group):
            if _bare(local_tag(ref.tag)) == "ignored_collision_filter_group" and ref.get("name") in empty:
                group.remove(ref)
    for joint in root:
        if local_tag(joint.tag) != "joint":
            continue
        for mimic in [c for c in joint if local_tag(c.tag) == "mimic"]:
            if mimic.get("joint") not in joints:
                logger.warning("%s: joint %r mimics %r, which is not in the hand below %r: its mimic is "
                               "dropped", path.name, joint.get("name"), mimic.get("joint"), root_link)
                joint.remove(mimic)
    for mesh in root.iter():
        if local_tag(mesh.tag) == "mesh" and mesh.get("filename"):
            name = mesh.get("filename")
            if "://" not in name and not Path(name).is_absolute():
                mesh.set("filename", str((base / name).resolve()))
    return ET.ElementTree(root)


def cut_to_subtree(robot: RobotModel, root_link: str, cache_dir: str | Path | None = None,
                   where: str = "root_link") -> RobotModel:
    """The robot with only root_link's subtree, from a cut copy of its URDF in the cache.

    The copy is named <stem>__<root_link>_<digest>.urdf (digest of the source's bytes and the
    root link) under <cache>/hands/; the model keeps the robot's name with "/<root_link>" added.
    """
    from sipcc_drake.geometry.cache import default_cache_dir

    # the file Drake parses: package URIs already resolved and meshes converted (description_intake)
    source = Path(robot.drake_path)
    if source.suffix.lower() != ".urdf":
        raise ModelError(f"robot description {str(source)!r}: root_link can cut a URDF only, "
                         f"not {source.suffix!r}")
    digest = hashlib.sha256(source.read_bytes() + root_link.encode()).hexdigest()[:16]
    out_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    out = out_dir / "hands" / f"{source.stem}__{root_link}_{digest}.urdf"
    if not out.is_file():
        tree = cut_urdf(source, root_link, where)
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_suffix(".urdf.partial")
        tree.write(partial, encoding="unicode", xml_declaration=True)
        partial.replace(out)
    cut = resolve_robot(out, floating_base=robot.floating_base)
    return dataclasses.replace(cut, name=f"{robot.name}/{root_link}")
