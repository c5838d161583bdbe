# Thesis Table IX: the three-link simulation arm of chapter V (Tables X, XI, Fig. 16).
# Solid aluminium rods, radius 0.5 in, E = 10e6 lbf/in^2: EI = E*pi*R^4/4 = 490873.85 lbf*in^2.
# Weight: aluminium 0.0975 lbf/in^3 * pi * R^2 = 0.076576 lbf/in (thesis README).
# Gauges are not in the thesis (its simulation computes deflections by the energy method);
# we place two per link at 0.2 L and 0.7 L on the surface (U = R) so that the strain path of the
# controller can run on this arm too.
name: feng3
units: {length: in, force: lbf, angle: deg}
gravity: [0.0, -1.0]
payload: 10.0
links:
  - length: 30.0
    EI: "10e6*pi*0.5**4/4"
    weight_per_length: "0.0975*pi*0.5**2"
    gauges:
      - {at: 6.0, offset: 0.5}
      - {at: 21.0, offset: 0.5}
  - length: 20.0
    EI: "10e6*pi*0.5**4/4"
    weight_per_length: "0.0975*pi*0.5**2"
    gauges:
      - {at: 4.0, offset: 0.5}
      - {at: 14.0, offset: 0.5}
  - length: 5.0
    EI: "10e6*pi*0.5**4/4"
    weight_per_length: "0.0975*pi*0.5**2"
    gauges:
      - {at: 1.0, offset: 0.5}
      - {at: 3.5, offset: 0.5}
