"""The kinematic tree of a URDF file: links (name, mass, centre of mass) and joints (type, parent,
child, origin, axis, mimic), with the line of every element, read with the standard library's
expat (flexarm import-urdf needs no mesh, collision or scene-graph library).

Robots as they ship: a default namespace on <robot> (Drake's `xmlns="https://drake.mit.edu"`)
and prefixed extension elements (`drake:...`, `gazebo`) are read by their local names and the
extensions ignored. Refused, each with the line: XML that is not well-formed, a DOCTYPE or an
entity declaration (nothing expands or reaches out), a missing name or link attribute, a number
that is not one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from xml.parsers import expat

import numpy as np

from flexarm.errors import InputError, located
from flexarm.numbers import is_decimal


class UrdfError(InputError):
    def __init__(self, path, line, where, message):
        super().__init__(located(path, line, where, message))


@dataclass
class Element:
    tag: str                       # local name (namespace dropped)
    attrs: dict
    line: int
    children: list = field(default_factory=list)

    def find(self, tag):
        return next((c for c in self.children if c.tag == tag), None)


@dataclass
class Inertial:
    mass: float | None
    origin: np.ndarray             # 4x4


@dataclass
class Link:
    name: str
    inertial: Inertial | None
    line: int


@dataclass
class Joint:
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray             # 4x4, parent link frame -> joint frame
    axis: np.ndarray | None        # in the joint frame; None: URDF's default (1, 0, 0)
    mimic: bool
    line: int


@dataclass
class Robot:
    name: str
    links: list
    joints: list
    line: int


def _local(name: str) -> str:
    # expat with a namespace separator gives "uri local"; a prefix without a declaration stays
    return name.rsplit(" ", 1)[-1].rsplit(":", 1)[-1]


def parse_xml(raw: bytes, path) -> Element:
    """The element tree with lines; no DTD, no entities."""
    p = expat.ParserCreate(namespace_separator=" ")
    root, stack = [], []

    def start(name, attrs):
        el = Element(_local(name), {_local(k): v for k, v in attrs.items()}, p.CurrentLineNumber)
        (stack[-1].children if stack else root).append(el)
        stack.append(el)

    def end(name):
        stack.pop()

    def refuse_doctype(*_):
        raise UrdfError(path, p.CurrentLineNumber, "", "a DOCTYPE is not accepted (URDF needs none)")

    def refuse_entity(*_):
        raise UrdfError(path, p.CurrentLineNumber, "", "an entity declaration is not accepted (URDF needs none)")

    p.StartElementHandler, p.EndElementHandler = start, end
    p.StartDoctypeDeclHandler = refuse_doctype
    p.EntityDeclHandler = refuse_entity
    try:
        p.Parse(raw, True)
    except expat.ExpatError as exc:
        raise UrdfError(path, exc.lineno, "", f"not well-formed XML: {expat.ErrorString(exc.code)}") from None
    if not root:
        raise UrdfError(path, None, "", "no root element")
    return root[0]


def _numbers(text, count, path, line, where, what) -> list[float]:
    parts = (text or "").split()
    if len(parts) != count:
        raise UrdfError(path, line, where, f"{what}: expected {count} numbers, got {text!r}")
    out = []
    for s in parts:
        # the project's one rule (flexarm.numbers): float() would take `1_01.042` as 101.042
        if not is_decimal(s):
            raise UrdfError(path, line, where, f"{what}: {s!r} is not a plain finite decimal number")
        v = float(s)
        if not math.isfinite(v):
            raise UrdfError(path, line, where, f"{what}: {s!r} is not a finite number")
        out.append(v)
    return out


def rpy_matrix(r, p, y) -> np.ndarray:
    """URDF's fixed-axis roll, pitch, yaw: R = Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _origin(el: Element | None, path, where) -> np.ndarray:
    T = np.eye(4)
    if el is None:
        return T
    xyz = _numbers(el.attrs.get("xyz", "0 0 0"), 3, path, el.line, where, "<origin> xyz")
    rpy = _numbers(el.attrs.get("rpy", "0 0 0"), 3, path, el.line, where, "<origin> rpy")
    T[:3, :3] = rpy_matrix(*rpy)
    T[:3, 3] = xyz
    return T


def _attr(el: Element, key, path, where):
    if key not in el.attrs:
        raise UrdfError(path, el.line, where, f"missing attribute {key!r}")
    return el.attrs[key]


def read_robot(raw: bytes, path) -> Robot:
    root = parse_xml(raw, path)
    if root.tag != "robot":
        raise UrdfError(path, root.line, root.tag, "the root element must be <robot>")
    links, joints = [], []
    for el in root.children:
        if el.tag == "link":
            name = _attr(el, "name", path, "link")
            where = f"link {name!r}"
            inertial = None
            i = el.find("inertial")
            if i is not None:
                m = i.find("mass")
                mass = None if m is None else _numbers(_attr(m, "value", path, where), 1, path, m.line,
                                                         where, "<inertial><mass value>")[0]
                inertial = Inertial(mass, _origin(i.find("origin"), path, where))
            links.append(Link(name, inertial, el.line))
        elif el.tag == "joint":
            name = _attr(el, "name", path, "joint")
            where = f"joint {name!r}"
            ends = {}
            for end in ("parent", "child"):
                e = el.find(end)
                if e is None:
                    raise UrdfError(path, el.line, where, f"a required element <{end}> is missing")
                ends[end] = _attr(e, "link", path, where)
            a = el.find("axis")
            axis = None if a is None else np.array(_numbers(a.attrs.get("xyz", "1 0 0"), 3, path, a.line,
                                                            where, "<axis> xyz"))
            joints.append(Joint(name, _attr(el, "type", path, where), ends["parent"], ends["child"],
                                _origin(el.find("origin"), path, where), axis, el.find("mimic") is not None,
                                el.line))
    return Robot(root.attrs.get("name", ""), links, joints, root.line)
