# Thesis Tables XII-XIII: the two-link experimental arm of chapter VI.
# Link 1 an aluminium cylinder, link 2 a composite hollow cylinder; both identified by loading
# tests, so they carry Z constants and no EI (their stiffness, weight, gauge places and the
# payload are not given in the thesis). Deflections come from the strains alone.
name: feng2
units: {length: in, force: lbf, angle: deg}
gravity: [0.0, -1.0]
links:
  - length: 21.0
    Z: [79.89, 186.41, 0.0, 26.21, 0.83, 0.0]
  - length: 28.0
    Z: [185.68, 584.90, 0.0, 11.85, 31.96, 0.0]
