# Thesis Table I: the aluminium calibration bar (one link, solid circular section).
# EI = E*pi*R^4/4 with E = 10e6 lbf/in^2, R = 0.25 in; gauges on the surface (U = R).
# Its weight is neglected, as in Table III's theoretical row.
name: alu_bar
units: {length: in, force: lbf, angle: deg}
links:
  - length: 20.0
    EI: "10e6*pi*0.25**4/4"
    weight_per_length: 0.0
    gauges:
      - {at: 5.0, offset: 0.25}
      - {at: 15.0, offset: 0.25}
