# A test arm for effects in the generated code (issue 20): feng3 (thesis Table IX) with one of
# every named effect the kinematics carry and terms of every quantity, one on a recording column
# (temperature), one in q (solved by Newton steps in the IK) and a drift in `sample`, which no
# controller can know at run time and `flexarm derive` leaves out (its manifest says so).
# Derived and drift-checked like the thesis arms (Makefile, embedded/build.py).
name: feng3_effects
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
effects:
  - {effect: joint_offset, joint: 2, value: 0.2}
  - {effect: joint_compliance, joint: 1, value: 1.0e-4}
  - {effect: joint_backlash, joint: 3, value: 0.08}
  - {effect: link_length, link: 2, value: 0.05}
  - {effect: gauge_gain, link: 1, gauge: 2, value: 0.03}
  - {effect: shear, link: 1, value: 2.0e-6}
  - {effect: tip_weight, link: 2, value: 1.0}
  - {effect: gravity_tilt, value: 0.5}
  - effect: encoder_scale
    joint: 1
    quantity: joint_angle
    expression: "0.002*q1 + 0.0005*q2"
  - effect: transmission_error
    joint: 2
    quantity: joint_angle
    expression: "0.05*sin(2*pi/180*q2 + 0.3)"
  - effect: nonlinear_stiffness
    joint: 2
    quantity: joint_angle
    expression: "-2.0e-7*tau2*abs(tau2)"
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
    link: 3
    gauge: 2
    quantity: gauge
    expression: "2.5"
  - effect: drift
    joint: 3
    quantity: joint_angle
    expression: "0.0002*sample"
