# chain4 (the redundant 4-link test arm) with the effects and terms a diagnosis writes
# (`flexarm diagnose --improved`): every named effect the kinematics carry, terms of every
# quantity, a temperature column, a term in q (Newton steps in the IK), one in the joint's
# history dir4 (a run-time input the controller keeps), and a drift in `sample`, which no
# controller knows at run time (left out). The test arm of effects on a redundant arm
# (tests/test_effects_redundant.py, `make embedded`).
name: chain4_effects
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
effects:
  - {effect: joint_offset, joint: 2, value: 0.2}
  - {effect: joint_compliance, joint: 1, value: 1.0e-4}
  - {effect: joint_backlash, joint: 3, value: 0.08}
  - {effect: link_length, link: 2, value: 0.05}
  - {effect: gauge_gain, link: 1, gauge: 2, value: 0.03}
  - {effect: shear, link: 1, value: 2.0e-6}
  - {effect: tip_weight, link: 3, value: 0.5}
  - {effect: gravity_tilt, value: 0.5}
  - effect: encoder_scale
    joint: 1
    quantity: joint_angle
    expression: "0.002*q1 + 0.0005*q2"
  - effect: transmission_error
    joint: 3
    quantity: joint_angle
    expression: "0.05*sin(2*pi/180*q3 + 0.3)"
  - effect: nonlinear_stiffness
    joint: 2
    quantity: joint_angle
    expression: "-2.0e-7*tau2*abs(tau2)"
  - effect: encoder_play
    joint: 4
    quantity: joint_angle
    expression: "-0.03*dir4"
  - effect: thermal_expansion
    link: 1
    quantity: link_length
    expression: "0.0004*(temperature - 20)"
  - effect: gauge_thermal
    link: 2
    gauge: 1
    quantity: gauge
    expression: "0.8*(temperature - 20)"
  - effect: gauge_offset
    link: 4
    gauge: 2
    quantity: gauge
    expression: "2.5"
  - effect: drift
    joint: 3
    quantity: joint_angle
    expression: "0.0002*sample"
