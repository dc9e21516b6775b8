# A second domain: a robot and a human assemble a product at the workbench
# from parts kept in the store, and inspect it.
name: assembly
domain: ../domains/assembly
locations: [store, bench, dock]
agents:
  - {name: robot, type: robot, at: dock}
  - {name: human, type: human, at: bench}
objects:
  - {name: gear, type: part, at: store}
  - {name: shaft, type: part, at: store}
  - {name: cover, type: part, at: bench}
init:
  - hand-free robot
  - hand-free human
  - workbench bench
goal:
  - mounted gear
  - mounted shaft
  - mounted cover
  - inspected gear
state:
  agents:
    human: {knowledge: 1, motivation: 0, capacity: 0}
