# The paper's scenario (ICRA 2022, Fig. 3): a robot and a human must bring the
# green box from wp3 to wp2 and the blue box from wp4 to wp5.
name: paper
domain: ../domains/paper
base_cost: 1        # added to every action's cost
time_weight: 0.125  # weight of total-time in the metric: prefers parallel plans (docs/experiments.md)
locations: [wp1, wp2, wp3, wp4, wp5]
agents:
  - {name: robot, type: robot, at: wp1}
  - {name: human, type: human, at: wp4}
objects:
  - {name: green, type: box, at: wp3}
  - {name: blue, type: box, at: wp4}
init:
  - hand-free robot
  - hand-free human
goal:
  - at green wp2
  - at blue wp5
# All agent costs low: the human knows the task a little less well than the robot.
state:
  max_cost: 10
  agents:
    robot: {knowledge: 0, motivation: 0, capacity: 0}
    human: {knowledge: 1, motivation: 0, capacity: 0}
