"""An arm file from a planar serial chain described in URDF, its kinematic tree read by
flexarm.derive.urdf_xml (the command: `flexarm import-urdf`, flexarm.derive.urdf_import_cmd).

- Links: one per revolute (or continuous) joint, from its origin to the next one's; the last one
  ends at the tool point: the frame of a fixed joint after the last moving one, or of the link
  named by --tool, moved by --tool-offset (in that frame) when given. An undeclared `world` is
  the fixed root.
- The plane: every joint axis parallel to the first one's (either sense); offsets along the
  axis (links stacked beside each other) leave the planar kinematics alone and are dropped.
- Base frame (conventions.md): z along the first axis, y up (URDF's z, REP 103), x horizontal,
  the sense of z chosen so that link 1 at zero points to x >= 0. A joint whose axis points the
  other way turns clockwise: its flexarm angle is minus the URDF one. The links' directions at
  the URDF zero give each joint an angle offset; both are written into the file's comments, and
  where the base frame sits in the URDF into its `base_frame`. A horizontal arm gets
  `gravity: none`.
- Weights from the masses of each moving body (the link and all that a fixed joint holds to
  it): uniform along the link when the centre of mass is at its middle, otherwise a uniform
  part and a lumped weight that keep the total and the centre (at the tip when the centre is
  beyond the middle; at the root otherwise, which sits on the previous link's tip).
- No stiffness in URDF: EI is a placeholder the arm reader refuses until it is filled, or
  `--EI VALUE` for every link.

Refused, with the joint's or link's name: prismatic, floating, planar or mimic joints, branches
(two ways from one link to moving joints), axes not parallel, a plane that gravity crosses at a
slant, a centre of mass beyond the link's ends. Bad input: one line naming the file, the line
and the element.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flexarm import tolerances as tol
from flexarm.comments import comment_safe
from flexarm.derive.urdf_xml import Link as Link_
from flexarm.derive.urdf_xml import UrdfError, read_robot
from flexarm.names import FILL_IN as _FILL

# the arm reader refuses this until it is replaced (flexarm.derive.armfile.EI_PLACEHOLDER)
EI_PLACEHOLDER = f"{_FILL} bending stiffness EI (URDF has none)"
UNITS = {  # --units: length per metre, force per newton, the names written into the file
    "in": {"per_m": 1 / 0.0254, "per_N": 1 / 4.4482216152605, "length": "in", "force": "lbf"},
    "m": {"per_m": 1.0, "per_N": 1.0, "length": "m", "force": "N"},
}
WORLD = "world"                      # the fixed frame a URDF may refer to without declaring it
STANDARD_GRAVITY = 9.80665           # m/s^2: weight = mass * g0 (so 1 lbf is the weight of 1 lb)
MOVING = {"revolute", "continuous"}
REFUSED = {"prismatic": "a prismatic joint (flexarm arms have revolute joints only)",
           "floating": "a floating joint (six degrees of freedom, not a planar arm joint)",
           "planar": "a planar joint (two translations, not an arm joint)"}


@dataclass
class Link:
    length: float
    weight_per_length: float
    tip_weight: float
    sign: int             # flexarm angle = sign * URDF angle + offset
    offset: float         # rad
    joint: str
    notes: list


# --------------------------------------------------------------------------- reading

def read_urdf(path: Path, raw: bytes | None = None):
    """The file's kinematic tree (flexarm.derive.urdf_xml) and the source line of each element."""
    try:
        raw = path.read_bytes() if raw is None else raw
    except OSError as exc:
        raise UrdfError(path, None, "", f"cannot read: {exc.strerror}") from None
    robot = read_robot(raw, path)
    lines = {("link", k.name): k.line for k in robot.links}
    lines.update({("joint", j.name): j.line for j in robot.joints})
    lines[("robot", None)] = robot.line
    return robot, lines


def _name(kind, name) -> str:
    return f"{kind} {name!r}"


# --------------------------------------------------------------------------- the chain

class _Model:
    """The URDF tree and the checks that name what they refuse."""

    def __init__(self, robot, lines, path):
        self.path, self.lines = path, lines
        self.links = {}
        self.notes = []
        for link in robot.links:
            if link.name in self.links:
                self.fail("link", link.name, "two links have this name")
            self.links[link.name] = link
        # Drake's and Gazebo's convention: a joint may hang the robot from `world` undeclared
        if any(j.parent == WORLD for j in robot.joints) and WORLD not in self.links:
            self.links[WORLD] = Link_(WORLD, None, None)
            self.notes.append(f"link {WORLD!r} is not declared: taken as the fixed world frame, the root")
        self.children: dict[str, list] = {name: [] for name in self.links}
        self.parent_of = {}
        for j in robot.joints:
            for end in (j.parent, j.child):
                if end not in self.links:
                    self.fail("joint", j.name, f"refers to link {end!r}, which the file does not define")
            if j.child in self.parent_of:
                self.fail("joint", j.name, f"link {j.child!r} is already the child of joint "
                          f"{self.parent_of[j.child].name!r}: a link has one parent")
            self.parent_of[j.child] = j
            self.children[j.parent].append(j)
        roots = [n for n in self.links if n not in self.parent_of]
        if len(roots) != 1:
            self.fail("robot", None, "expected one root link, found "
                      + (", ".join(repr(r) for r in roots) if roots else "none (a loop)"))
        self.root = roots[0]

    def fail(self, kind, name, message):
        raise UrdfError(self.path, self.lines.get((kind, name)),
                        _name(kind, name) if name else kind, message)

    def moves(self, joint) -> bool:
        """Whether the joint, or any below it, is not fixed (a loop, not a recursion: a URDF may
        hang thousands of fixed sensor frames one below the other)."""
        stack = [joint]
        while stack:
            j = stack.pop()
            if j.type != "fixed":
                return True
            stack.extend(self.children[j.child])
        return False

    def origin(self, joint) -> np.ndarray:
        return joint.origin

    def way_to(self, link) -> list:
        """The joints from the root to `link`."""
        out = []
        while link in self.parent_of:
            out.append(self.parent_of[link])
            link = self.parent_of[link].parent
        return out[::-1]

    def check_type(self, joint):
        if joint.type in REFUSED:
            self.fail("joint", joint.name, f"{REFUSED[joint.type]}: not importable")
        if joint.type not in MOVING | {"fixed"}:
            self.fail("joint", joint.name, f"type {joint.type!r} is not a URDF joint type")
        if joint.type in MOVING and joint.mimic:
            self.fail("joint", joint.name, "a mimic joint (its angle tied to another's) has no "
                      "place in an arm file, whose joints are independent")


@dataclass
class _Body:
    """A moving joint and the rigid body it turns (its child and all fixed to it)."""
    joint: object
    frame: np.ndarray        # the joint's frame in the root's, at the URDF zero
    axis: np.ndarray         # unit, in the root's frame
    mass: float
    centre: np.ndarray | None
    massless: list           # links of the body with no <inertial>


def chain(m: _Model, tool_link=None, tool_offset=None):
    """The moving bodies from the base outwards, the tool point (or None) and the last link.

    `tool_link` (--tool): the chain runs from the root to that link, whose frame (moved by
    `tool_offset`, --tool-offset, in that frame, m) is the tool point; what else hangs on the
    chain by fixed joints is carried as mass, a moving joint off it is a branch. Without it the
    chain is the one way to moving joints, and the tool the frame of the fixed joint(s) after
    the last moving one (moved by `tool_offset`), or the last link's frame with `tool_offset`."""
    if tool_link is not None and tool_link not in m.links:
        raise UrdfError(m.path, None, "--tool", f"no link named {tool_link!r} in the file (links: "
                        + ", ".join(sorted(m.links)) + ")")
    on_way = None if tool_link is None else m.way_to(tool_link)
    offset = np.zeros(3) if tool_offset is None else np.asarray(tool_offset, dtype=float)
    bodies, tool = [], None
    name, T = m.root, np.eye(4)
    current = None
    while True:
        for j in m.children[name]:
            m.check_type(j)
        if on_way is not None:
            nxt = next((j for j in on_way if j.parent == name), None)
            out = [nxt] if nxt is not None else []
            stray = [j for j in m.children[name] if j not in out and m.moves(j)]
            if stray:
                where = (f"below the tool link {tool_link!r}" if nxt is None else
                         f"off the way to the tool link {tool_link!r}")
                m.fail("joint", stray[0].name, f"moves {where}: an arm file is one serial chain "
                       "(choose another --tool, or fix the joint)")
        else:
            out = [j for j in m.children[name] if m.moves(j)]
        if len(out) > 1:
            m.fail("joint", out[1].name, f"a branch: link {name!r} leads to moving joints through "
                   + " and ".join(repr(j.name) for j in out) + "; an arm file is one serial chain "
                   "(--tool LINK names the link the arm ends at)")
        rigid = [j for j in m.children[name] if j not in out]
        if current is not None:
            _add_mass(m, current, name, T)
            for j in rigid:
                _add_fixed_subtree(m, current, j, T)
        if not out:
            if current is None:
                m.fail("link", name, "no revolute joint below the root: nothing to import")
            if on_way is not None or (not rigid and tool_offset is not None):
                tool = (T @ np.append(offset, 1.0))[:3]
                return bodies, tool, name
            if len(rigid) > 1:
                m.fail("joint", rigid[1].name, f"link {name!r} ends in several fixed joints ("
                       + ", ".join(repr(j.name) for j in rigid) + "): which one is the tool point is "
                       "ambiguous; name it with --tool LINK")
            if rigid:
                # a tool frame may be reached through further fixed joints: the last one counts
                j = rigid[0]
                Tt = T @ m.origin(j)
                while len(m.children[j.child]) == 1:
                    j = m.children[j.child][0]
                    Tt = Tt @ m.origin(j)
                tool = (Tt @ np.append(offset, 1.0))[:3]
            return bodies, tool, name
        j = out[0]
        Tj = T @ m.origin(j)
        if j.type in MOVING:
            axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
            if axis.shape != (3,) or not np.all(np.isfinite(axis)) or np.linalg.norm(axis) == 0:
                m.fail("joint", j.name, "<axis>: xyz must be three finite numbers, not all zero")
            current = _Body(j, Tj, Tj[:3, :3] @ (axis / np.linalg.norm(axis)), 0.0, None, [])
            bodies.append(current)
        name, T = j.child, Tj


def _add_mass(m, body: _Body, link_name, T):
    inertial = m.links[link_name].inertial
    if inertial is None or inertial.mass is None:
        body.massless.append(link_name)
        return
    mass = float(inertial.mass)
    if not math.isfinite(mass) or mass < 0:
        m.fail("link", link_name, f"<inertial><mass value>: must be a finite number >= 0, got {mass:g}")
    O = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, dtype=float)
    if O.shape != (4, 4) or not np.all(np.isfinite(O)):
        m.fail("link", link_name, "<inertial><origin>: xyz and rpy must be three finite numbers each")
    c = (T @ O)[:3, 3]
    total = body.mass + mass
    if total > 0:
        prev = body.centre if body.centre is not None else c
        body.centre = (body.mass * prev + mass * c) / total
    body.mass = total


def _add_fixed_subtree(m, body, joint, T):
    stack = [(joint, T)]                 # depth first, in the file's order, without recursion
    while stack:
        j, Tp = stack.pop()
        Tc = Tp @ m.origin(j)
        _add_mass(m, body, j.child, Tc)
        for k in m.children[j.child]:
            m.check_type(k)
        stack.extend((k, Tc) for k in reversed(m.children[j.child]))


# --------------------------------------------------------------------------- the plane

@dataclass
class BaseFrame:
    """Where the arm file's base frame sits in the URDF's root frame (m): at joint 1, x and y
    its axes (z = x cross y, along joint 1's axis)."""
    link: str
    origin: np.ndarray
    x: np.ndarray
    y: np.ndarray
    horizontal: bool


def planar_links(m: _Model, bodies, tool, last_link, units) -> tuple[list[Link], list, BaseFrame]:
    notes = []
    a1 = bodies[0].axis
    for b in bodies[1:]:
        angle = math.degrees(math.acos(min(1.0, abs(float(b.axis @ a1)))))
        if angle > tol.URDF_PARALLEL_DEG:
            m.fail("joint", b.joint.name, f"axis {angle:.3g} deg away from joint "
                   f"{bodies[0].joint.name!r}'s: the chain is not planar")
    if tool is None:
        m.fail("link", last_link, "the chain ends here without a fixed joint to a tool frame, so "
               "the last link's length is not in the file; add one (e.g. 'tool0') at the end point")
    up = np.array([0.0, 0.0, 1.0])                       # REP 103: z up in the root frame
    points = [b.frame[:3, 3] for b in bodies] + [tool]
    z = a1.copy()
    slant = math.degrees(math.asin(min(1.0, abs(float(z @ up)))))
    if slant > tol.URDF_PARALLEL_DEG and 90.0 - slant > tol.URDF_PARALLEL_DEG:
        m.fail("joint", bodies[0].joint.name, f"the arm's plane is {slant:.3g} deg from "
               "vertical: gravity bends it out of the plane, which a planar model leaves out")
    vertical = slant <= tol.URDF_PARALLEL_DEG
    first = points[1] - points[0]
    if vertical:
        y = up - (up @ z) * z
        y /= np.linalg.norm(y)
        if float(np.cross(y, z) @ first) < 0:           # link 1 at zero towards x >= 0
            z = -z
    else:
        notes.append("the arm's plane is horizontal: gravity does not bend it in its plane, so "
                     "the file says `gravity: none` and every weight is written as 0")
        if float(z @ up) < 0:
            z = -z                                       # counter-clockwise seen from above
        f = first - (first @ z) * z
        if np.linalg.norm(f) == 0:
            m.fail("joint", bodies[0].joint.name, "link 1 has no length in the plane")
        x = f / np.linalg.norm(f)
        y = np.cross(z, x)
    x = np.cross(y, z)
    links, theta_prev = [], 0.0
    per_m, weight_per_kg = units["per_m"], STANDARD_GRAVITY * units["per_N"]
    for i, b in enumerate(bodies):
        v = points[i + 1] - points[i]
        v_plane = np.array([v @ x, v @ y])
        length_m = float(np.hypot(*v_plane))
        end = f"joint {bodies[i + 1].joint.name!r}" if i + 1 < len(bodies) else "the tool point"
        if not length_m > tol.URDF_MIN_LENGTH_M:
            m.fail("joint", b.joint.name, f"{end} is at the same place in the plane: link {i + 1} "
                   "would have no length")
        theta = math.atan2(v_plane[1], v_plane[0])
        sign = 1 if float(b.axis @ z) > 0 else -1
        offset = math.remainder(theta - theta_prev, 2 * math.pi)
        theta_prev = theta
        w, tip, root, lnotes = _distribution(m, b, points[i], v_plane, x, y, length_m)
        if b.mass == 0:
            lnotes.append("no mass in the URDF (" + (", ".join(repr(n) for n in b.massless)
                          + " without <inertial>" if b.massless else "mass 0") + "): weight 0")
        if not vertical:            # no weight bends it: nothing is lumped either
            w = tip = root = 0.0
            lnotes = [n for n in lnotes if "lumped" not in n]
        if root and i > 0:
            links[-1].tip_weight += root * weight_per_kg
        elif root:
            lnotes.append(f"{root:.6g} kg of link 1 is lumped on the base joint, where it bends nothing")
        links.append(Link(length_m * per_m, w * weight_per_kg / per_m, tip * weight_per_kg,
                          sign, offset, b.joint.name, lnotes))
    return links, notes, BaseFrame(m.root, points[0].copy(), x, y, not vertical)


def _distribution(m, b: _Body, root_point, v_plane, x, y, L):
    """Uniform kg/m over the link and lumped kg at its tip and root, keeping mass and centre."""
    if b.mass == 0 or b.centre is None:
        return 0.0, 0.0, 0.0, []
    u = v_plane / L
    rel = b.centre - root_point
    c = np.array([rel @ x, rel @ y])
    s = float(c @ u)                       # along the link, from its root
    off = float(u[0] * c[1] - u[1] * c[0])
    notes = []
    if abs(off) > tol.URDF_COM_REL * L:
        notes.append(f"centre of mass {off:.4g} m off the link's line: only its place along the "
                     "link is kept")
    if s < -tol.URDF_COM_REL * L or s > (1 + tol.URDF_COM_REL) * L:
        m.fail("joint", b.joint.name, f"the centre of mass of the body it turns is {s:.6g} m "
               f"along the link, outside the link [0, {L:.6g}]: no weights on the link keep it")
    s = min(max(s, 0.0), L)
    if abs(s / L - 0.5) <= tol.URDF_COM_REL:
        return b.mass / L, 0.0, 0.0, notes
    if s > L / 2:
        tip = b.mass * (2 * s / L - 1)
        notes.append(f"tip_weight: {tip:.6g} kg of its {b.mass:.6g} kg lumped at the tip, the rest spread "
                     f"uniformly, to keep the centre of mass at {s:.6g} m from the root (the middle is "
                     f"{L / 2:.6g} m)")
        return (b.mass - tip) / L, tip, 0.0, notes
    root = b.mass * (1 - 2 * s / L)
    notes.append(f"{root:.6g} kg of its {b.mass:.6g} kg lumped at the root (the previous link's "
                 f"tip_weight), the rest spread uniformly, to keep the centre of mass at {s:.6g} m from "
                 f"the root (the middle is {L / 2:.6g} m)")
    return (b.mass - root) / L, 0.0, root, notes


# --------------------------------------------------------------------------- the arm file

def arm_yaml(name: str, source: str, links: list[Link], notes: list, units: dict, EI,
             gauges=None, frame: BaseFrame | None = None) -> str:
    lu, fu = units["length"], units["force"]
    out = [f"# Imported by `flexarm import-urdf` from {source}.",
           "# Lengths from the joint origins (the last to the tool point), weights from the masses",
           f"# (weight = mass * {STANDARD_GRAVITY} m/s^2, in {fu}). URDF carries no stiffness:",
           "# EI given by --EI." if EI is not None else
           "# fill in each EI (or give Z constants) before use.",
           "# Joint angles: flexarm q_i = sign * URDF angle + offset (conventions.md frames):"]
    if gauges is not None:
        out.insert(4, f"# Gauges (not in URDF) by --gauges: at {gauges[0]:g} L and {gauges[1]:g} L from "
                      f"each free end, {gauges[2]:g} {lu} from the neutral surface.")
    for i, k in enumerate(links, 1):
        out.append(f"#   q{i} = {'+' if k.sign > 0 else '-'}{k.joint} {'+' if k.offset >= 0 else '-'} "
                   f"{abs(math.degrees(k.offset)):.12g} deg")
    if any(k.tip_weight for k in links):
        out.append("# Tip weights: lumped where a body's centre of mass is off its link's middle (the "
                   "links' notes say how much and why).")
    out += [f"# note: {n}" for n in notes]
    out += [f"name: {name}", f"units: {{length: {lu}, force: {fu}, angle: deg}}",
            "gravity: none" if frame is not None and frame.horizontal else "gravity: [0.0, -1.0]"]
    if frame is not None:
        vec = lambda v: "[" + ", ".join(_num(c + 0.0) for c in v) + "]"
        out += ["# The base frame in the URDF: joint 1 at `origin` (m) of the root link's frame, the",
                "# arm's x and y along `x` and `y` there (z = x cross y, along joint 1's axis). A pose",
                "# (x, y, phi) of `fk` maps back as origin + (x x_axis + y y_axis) * (m per length unit).",
                f"base_frame: {{urdf_link: {_quoted(frame.link)}, origin: {vec(frame.origin)}, "
                f"x: {vec(frame.x)}, y: {vec(frame.y)}}}"]
    out.append("links:")
    for i, k in enumerate(links, 1):
        out += [f"  - length: {_num(k.length)}",
                f"    EI: {_num(EI) if EI is not None else _quoted(EI_PLACEHOLDER + f', {fu}*{lu}^2')}",
                f"    weight_per_length: {_num(k.weight_per_length)}"]
        if k.tip_weight:
            out.append(f"    tip_weight: {_num(k.tip_weight)}")
        if gauges is not None:
            h1, h2, u = gauges
            out.append(f"    gauges: [{{at: {_num(h1 * k.length)}, offset: {_num(u)}}}, "
                       f"{{at: {_num(h2 * k.length)}, offset: {_num(u)}}}]")
        out += [f"    # link {i}, turned by joint {k.joint!r}: {n}" for n in k.notes]
    # URDF names reach the comments (XML keeps `&#10;` a newline): each stays on its line
    return "\n".join(comment_safe(s) if s.lstrip().startswith("#") else s for s in out) + "\n"


def _num(v: float) -> str:
    text = f"{float(v):.12g}"
    return text if any(ch in text for ch in ".e") else text + ".0"


def _quoted(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def arm_name(robot_name: str) -> str:
    name = re.sub(r"[^a-z0-9_-]+", "_", (robot_name or "").lower()).strip("_")
    return name or "imported"


def import_urdf(path, units="in", EI=None, name=None, gauges=None, tool=None,
                tool_offset=None, raw: bytes | None = None) -> tuple[str, list[Link], list]:
    """`tool`: the link the arm ends at (--tool), `tool_offset`: the tool point in the tool's
    frame, m (--tool-offset); `raw`: the file's bytes when already read (a pipe reads once)."""
    path = Path(path)
    robot, lines = read_urdf(path, raw)
    m = _Model(robot, lines, path)
    bodies, tool, last = chain(m, tool, tool_offset)
    if len(bodies) > 6:
        m.fail("joint", bodies[6].joint.name, f"{len(bodies)} revolute joints: an arm file has 1 to 6 links")
    links, notes, frame = planar_links(m, bodies, tool, last, UNITS[units])
    for k in links:              # finite masses can still make an infinite weight (1e308 kg * g)
        for what, v in (("length", k.length), ("weight per length", k.weight_per_length),
                        ("tip weight", k.tip_weight)):
            if not math.isfinite(v):
                m.fail("joint", k.joint, f"the link's {what} is beyond double range in {units} "
                       "(a mass or length far out of range)")
    notes = m.notes + notes
    text = arm_yaml(name or arm_name(robot.name), path.name, links, notes, UNITS[units], EI, gauges, frame)
    return text, links, notes
