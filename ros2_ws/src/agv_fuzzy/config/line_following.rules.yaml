# Line following (the paper's first level): error and change of error to steering and speed.
# error = line distance + lookahead x line angle [m], positive = line to the left; see docs/fuzzy.md.
name: line_following
description: 'PD-like table: steer toward the line, slow down when far from it.'
options: {and: min, or: max, implication: min, aggregation: max, defuzzification: centroid}
inputs:
  error:
    # Sets every 0.35 m: at every 0.5 m the cart ran 0.28 m outside an 8 m radius curve (the
    # offset that steers it round); at 0.35 m, 0.19 m, and 0.25 m stole too much yaw from the
    # obstacle engine beside a barrel (docs/fuzzy.md).
    universe: [-1.05, 1.05, 101]
    sets:
      NB: [trimf, -1.4, -1.05, -0.7]
      NM: [trimf, -1.05, -0.7, -0.35]
      NS: [trimf, -0.7, -0.35, 0.0]
      ZE: [trimf, -0.35, 0.0, 0.35]
      PS: [trimf, 0.0, 0.35, 0.7]
      PM: [trimf, 0.35, 0.7, 1.05]
      PB: [trimf, 0.7, 1.05, 1.4]
    unit: m
  error_rate:
    universe: [-1.5, 1.5, 101]
    sets:
      NB: [trimf, -2.0, -1.5, -1.0]
      NM: [trimf, -1.5, -1.0, -0.5]
      NS: [trimf, -1.0, -0.5, 0.0]
      ZE: [trimf, -0.5, 0.0, 0.5]
      PS: [trimf, 0.0, 0.5, 1.0]
      PM: [trimf, 0.5, 1.0, 1.5]
      PB: [trimf, 1.0, 1.5, 2.0]
    unit: m/s
outputs:
  yaw_rate:
    universe: [-0.9, 0.9, 101]
    sets:
      NB: [trimf, -1.2, -0.9, -0.6]
      NM: [trimf, -0.9, -0.6, -0.3]
      NS: [trimf, -0.6, -0.3, -0.0]
      ZE: [trimf, -0.3, -0.0, 0.3]
      PS: [trimf, 0.0, 0.3, 0.6]
      PM: [trimf, 0.3, 0.6, 0.9]
      PB: [trimf, 0.6, 0.9, 1.2]
    unit: rad/s
    fallback: 0.0
  speed:
    universe: [0.0, 1.0, 101]
    unit: fraction of top speed
    fallback: 0.0
    sets:
      S: [trimf, -0.5, 0.0, 0.5]
      M: [trimf, 0.0, 0.5, 1.0]
      F: [trimf, 0.5, 1.0, 1.5]
rules: ['if error is NB and error_rate is NB then yaw_rate is NB, speed is S', 'if error is NB and error_rate
    is NM then yaw_rate is NB, speed is S', 'if error is NB and error_rate is NS then yaw_rate is NB,
    speed is S', 'if error is NB and error_rate is ZE then yaw_rate is NB, speed is S', 'if error is NB
    and error_rate is PS then yaw_rate is NM, speed is S', 'if error is NB and error_rate is PM then yaw_rate
    is NS, speed is S', 'if error is NB and error_rate is PB then yaw_rate is ZE, speed is S', 'if error
    is NM and error_rate is NB then yaw_rate is NB, speed is S', 'if error is NM and error_rate is NM
    then yaw_rate is NB, speed is M', 'if error is NM and error_rate is NS then yaw_rate is NB, speed
    is M', 'if error is NM and error_rate is ZE then yaw_rate is NM, speed is M', 'if error is NM and
    error_rate is PS then yaw_rate is NS, speed is M', 'if error is NM and error_rate is PM then yaw_rate
    is ZE, speed is M', 'if error is NM and error_rate is PB then yaw_rate is PS, speed is S', 'if error
    is NS and error_rate is NB then yaw_rate is NB, speed is S', 'if error is NS and error_rate is NM
    then yaw_rate is NB, speed is M', 'if error is NS and error_rate is NS then yaw_rate is NM, speed
    is F', 'if error is NS and error_rate is ZE then yaw_rate is NS, speed is F', 'if error is NS and
    error_rate is PS then yaw_rate is ZE, speed is F', 'if error is NS and error_rate is PM then yaw_rate
    is PS, speed is M', 'if error is NS and error_rate is PB then yaw_rate is PM, speed is S', 'if error
    is ZE and error_rate is NB then yaw_rate is NB, speed is S', 'if error is ZE and error_rate is NM
    then yaw_rate is NM, speed is M', 'if error is ZE and error_rate is NS then yaw_rate is NS, speed
    is F', 'if error is ZE and error_rate is ZE then yaw_rate is ZE, speed is F', 'if error is ZE and
    error_rate is PS then yaw_rate is PS, speed is F', 'if error is ZE and error_rate is PM then yaw_rate
    is PM, speed is M', 'if error is ZE and error_rate is PB then yaw_rate is PB, speed is S', 'if error
    is PS and error_rate is NB then yaw_rate is NM, speed is S', 'if error is PS and error_rate is NM
    then yaw_rate is NS, speed is M', 'if error is PS and error_rate is NS then yaw_rate is ZE, speed
    is F', 'if error is PS and error_rate is ZE then yaw_rate is PS, speed is F', 'if error is PS and
    error_rate is PS then yaw_rate is PM, speed is F', 'if error is PS and error_rate is PM then yaw_rate
    is PB, speed is M', 'if error is PS and error_rate is PB then yaw_rate is PB, speed is S', 'if error
    is PM and error_rate is NB then yaw_rate is NS, speed is S', 'if error is PM and error_rate is NM
    then yaw_rate is ZE, speed is M', 'if error is PM and error_rate is NS then yaw_rate is PS, speed
    is M', 'if error is PM and error_rate is ZE then yaw_rate is PM, speed is M', 'if error is PM and
    error_rate is PS then yaw_rate is PB, speed is M', 'if error is PM and error_rate is PM then yaw_rate
    is PB, speed is M', 'if error is PM and error_rate is PB then yaw_rate is PB, speed is S', 'if error
    is PB and error_rate is NB then yaw_rate is ZE, speed is S', 'if error is PB and error_rate is NM
    then yaw_rate is PS, speed is S', 'if error is PB and error_rate is NS then yaw_rate is PM, speed
    is S', 'if error is PB and error_rate is ZE then yaw_rate is PB, speed is S', 'if error is PB and
    error_rate is PS then yaw_rate is PB, speed is S', 'if error is PB and error_rate is PM then yaw_rate
    is PB, speed is S', 'if error is PB and error_rate is PB then yaw_rate is PB, speed is S']
