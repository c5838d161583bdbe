# ASSUMPTIONS for simulating the two-link experiment of thesis chapter VI (Tables XVII-XX).
# The thesis gives only the lengths and the identified Z constants of this arm (arms/feng2.yaml);
# the plant needs stiffness, weight and gauge places, and the payload is "unknown". Chosen here:
# - Kinematic length of link 2: 27.5 in, not Table XIII's 28.00. The thesis' rigid-body joint
#   commands (Tables XVII-XX, theta1, theta2) are the rigid IK of L1 = 21.0, L2 = 27.5 to 0.003 in
#   at all four targets; with 28.0 they miss by 1.4-3.5 deg.
# - Gauges: half bridges (a gauge above and below, reading twice the surface strain), so the
#   offset is the diameter. For a uniform link Z1..Z6 depend only on L, H1, H2, U; fitting them
#   to Table XII gives H = 10.43, 15.51 in, U = 0.814 in (Z = 80.6, 190.2, -, 25.4, 0.37 vs 79.89,
#   186.41, -, 26.21, 0.83): a solid aluminium rod of radius 0.407 in, whose EI and weight follow.
#   Table XIII is not matched by any uniform link (best: H = 0.5, 22.15 in, U = 0.647 in gives
#   Z = 103, 481, -, 16.5, 26.0 vs 185.68, 584.90, -, 11.85, 31.96); this file uses that fit.
# - Link 2's EI (6.5e4 lbf in^2, a composite tube) and the payload (5 lbf) are fitted so that the
#   compensation loop's joint corrections (compensated minus rigid theta) match the thesis' to
#   0.06 deg at all four targets; link 2 weighs 0.015 lbf/in and the elbow motor (E352 with its
#   1:180 gearbox, mounted at joint 2) 2 lbf, both guesses.
# The controller uses the Z derived from this geometry (run `flexarm zconstants` to see them).
name: feng2_sim
units: {length: in, force: lbf, angle: deg}
gravity: [0.0, -1.0]
payload: 5.0
links:
  - length: 21.0
    EI: "10e6*pi*0.407**4/4"
    weight_per_length: "0.0975*pi*0.407**2"
    tip_weight: 2.0
    gauges:
      - {at: 10.43, offset: 0.814}
      - {at: 15.51, offset: 0.814}
  - length: 27.5
    EI: 6.5e4
    weight_per_length: 0.015
    gauges:
      - {at: 0.5, offset: 0.647}
      - {at: 22.15, offset: 0.647}
