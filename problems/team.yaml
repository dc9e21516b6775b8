# A team on the paper's domain: a robot and two humans, Alice and Bob, must
# bring four boxes to their places across six locations.
name: team
domain: ../domains/paper
base_cost: 1
time_weight: 0.125
locations: [wp1, wp2, wp3, wp4, wp5, wp6]
agents:
  - {name: robot, type: robot, at: wp1}
  - {name: alice, type: human, at: wp4}
  - {name: bob, type: human, at: wp6}
objects:
  - {name: green, type: box, at: wp3}
  - {name: blue, type: box, at: wp4}
  - {name: red, type: box, at: wp6}
  - {name: yellow, type: box, at: wp1}
init:
  - hand-free robot
  - hand-free alice
  - hand-free bob
goal:
  - at green wp2
  - at blue wp5
  - at red wp3
  - at yellow wp6
state:
  max_cost: 10
  agents:
    robot: {knowledge: 0, motivation: 0, capacity: 0}
    alice: {knowledge: 1, motivation: 0, capacity: 0}
    bob: {knowledge: 1, motivation: 0, capacity: 0}
