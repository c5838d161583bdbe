"""An arm as a PyNite frame (PyNiteFEA, an established FE library): linear and P-Delta analysis.

The links are laid out undeflected at the joint angles, each cut into prismatic members (EI and G
taken at the member's middle, so a tapered link converges at O(h^2)), rigidly joined, clamped at
the base; gravity loads are member loads along the global direction, lumped tip weights and the
payload node loads. PyNite's P-Delta analysis adds each member's geometric stiffness (axial force
times the transverse displacements, P-delta and P-Delta) and iterates: second-order in the
loads, small in the displacements, so it has the beam-column effect but not the foreshortening of
a bent link. Only PyNite's nodal displacements are used: per link, the tip's transverse offset
from the root's rotated tangent (D) and the tip's rotation relative to the root (dth), both in
the small-displacement sense.
"""
from __future__ import annotations

import math

import numpy as np

E_REF = 1.0e7                 # any modulus: I = EI / E


def _members(link, per_link):
    """(s0, s1, EI, G) of members along the link, cut at every breakpoint of EI or G."""
    L = link.length
    cuts = sorted({0.0, L, *(L - sg.end for sg in link.EI.segments), *(L - sg.end for sg in link.weight.segments)})
    cuts = [c for c in cuts if 0.0 <= c <= L]
    out = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        k = max(2, int(round(per_link * (b - a) / L)))
        edges = np.linspace(a, b, k + 1)
        for s0, s1 in zip(edges[:-1], edges[1:]):
            lm = L - 0.5 * (s0 + s1)
            out.append((s0, s1, float(link.EI(np.array(lm))), float(link.weight(np.array(lm)))))
    return out


def analyse(links, q, payload=0.0, gravity=(0.0, -1.0), *, pdelta=True, per_link=80):
    """Per link (D, dth) from PyNite, q the joint angles (rad, relative as in conventions.md)."""
    from Pynite import FEModel3D
    m = FEModel3D()
    m.add_material("m", E_REF, E_REF / 2.6, 0.3, 0.0)
    gx, gy = gravity
    p = np.zeros(2)
    psi = 0.0
    node = "n0"
    m.add_node(node, 0.0, 0.0, 0.0)
    m.def_support(node, True, True, True, True, True, True)
    ends = []
    k = 0
    for i, link in enumerate(links):
        psi += q[i]
        t = np.array([math.cos(psi), math.sin(psi)])
        root = node
        for s0, s1, ei, g in _members(link, per_link):
            k += 1
            nxt = f"n{k}"
            x, y = p + s1 * t
            m.add_node(nxt, x, y, 0.0)
            m.def_support(nxt, False, False, True, True, True, False)
            sec = f"s{k}"
            # a huge area: the links are inextensible, as in the plant and the elastica
            m.add_section(sec, 1.0e6, ei / E_REF, ei / E_REF, ei / E_REF)
            m.add_member(f"m{k}", node, nxt, "m", sec)
            if g:
                m.add_member_dist_load(f"m{k}", "FX", g * gx, g * gx)
                m.add_member_dist_load(f"m{k}", "FY", g * gy, g * gy)
            node = nxt
        p = p + link.length * t
        load = link.tip_weight + (payload if i == len(links) - 1 else 0.0)
        if load:
            m.add_node_load(node, "FX", load * gx)
            m.add_node_load(node, "FY", load * gy)
        ends.append((root, node, psi))
    (m.analyze_PDelta if pdelta else m.analyze)(check_stability=False)
    # PyNite keeps results per load combination; with none defined it makes "Combo 1"
    combo = next(iter(m.load_combos))
    out = []
    for root, tip, psi in ends:
        r, e = m.nodes[root], m.nodes[tip]
        u = lambda n_: np.array([n_.DX[combo], n_.DY[combo]])
        rz0, rz1 = r.RZ[combo], e.RZ[combo]
        chord = np.array([e.X - r.X, e.Y - r.Y])
        rel = u(e) - u(r) - rz0 * np.array([-chord[1], chord[0]])
        nrm = np.array([math.sin(psi), -math.cos(psi)])
        out.append((float(rel @ nrm), float(-(rz1 - rz0))))
    return np.array(out)
