# A redundant 4-link planar chain (issue 13): links 20 down to 10 in, EI growing
# 2 % per inch along each link, two gauges per link. Not from the thesis: the test arm of the
# 4-6 link IK (tests, `make bench`, `make embedded`).
name: chain4
units: {length: in, force: lbf, angle: deg}
gravity: [0.0, -1.0]
payload: 2.0
links:
  - length: 20.0
    EI: "1e6*(1+0.02*l)"
    weight_per_length: "0.02"
    gauges:
      - {at: 4, offset: 0.5}
      - {at: 14, offset: 0.5}
  - length: 16.0
    EI: "1e6*(1+0.02*l)"
    weight_per_length: "0.02"
    gauges:
      - {at: 3.2, offset: 0.5}
      - {at: 11.2, offset: 0.5}
  - length: 13.0
    EI: "1e6*(1+0.02*l)"
    weight_per_length: "0.02"
    gauges:
      - {at: 2.6, offset: 0.5}
      - {at: 9.1, offset: 0.5}
  - length: 10.0
    EI: "1e6*(1+0.02*l)"
    weight_per_length: "0.02"
    gauges:
      - {at: 2, offset: 0.5}
      - {at: 7, offset: 0.5}
