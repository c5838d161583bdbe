# Thesis Table IV: the composite hollow cylinder, cross-section and moduli unknown.
# Its stiffness is unknown, so it carries Table VI's identified Z constants instead of EI.
# The gauge offset is not given in the thesis; it does not enter when Z is given.
name: composite_beam
units: {length: in, force: lbf, angle: deg}
links:
  - length: 27.5
    gauges:
      - {at: 15.0, offset: 0.5}
      - {at: 5.0, offset: 0.5}
    Z: [355.89, 912.55, 0.0, 42.25, 41.32, 0.0]
