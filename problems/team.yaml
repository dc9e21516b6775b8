# A team on the paper's domain: a robot and two humans, Alice and Bob, must
# bring the green box from wp3 to wp2 and the blue box from wp4 to wp5.
# Bob starts at wp6, away from both boxes: with everyone fine the robot and
# Alice split the work as in the paper, and Bob is the one who can cover when
# Table I's event hits Alice (sweep table1 --scenario team --humans all).
# Small enough for the default planner to search to the end (a plan in well
# under a second), so its plans do not depend on the machine's speed.
name: team
domain: ../domains/paper
base_cost: 1        # added to every action's cost
time_weight: 0.125  # weight of total-time in the metric: prefers parallel plans
locations: [wp1, wp2, wp3, wp4, wp5, wp6]
agents:
  - {name: robot, type: robot, at: wp1}
  - {name: alice, type: human, at: wp4}
  - {name: bob, type: human, at: wp6}
objects:
  - {name: green, type: box, at: wp3}
  - {name: blue, type: box, at: wp4}
init:
  - hand-free robot
  - hand-free alice
  - hand-free bob
goal:
  - at green wp2
  - at blue wp5
# As in the paper: the humans know the task a little less well than the robot.
state:
  max_cost: 10
  agents:
    robot: {knowledge: 0, motivation: 0, capacity: 0}
    alice: {knowledge: 1, motivation: 0, capacity: 0}
    bob: {knowledge: 1, motivation: 0, capacity: 0}
