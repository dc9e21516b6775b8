# A kitchen task in a domain hrcplan has never seen before it was shipped:
# the robot and a cook called "chef" must chop an onion and cook a carrot.
name: kitchen
domain: ../domains/kitchen
locations: [pantry, counter, board, stove]
agents:
  - {name: arm, type: robot, at: counter}
  - {name: chef, type: human, at: pantry}
objects:
  - {name: onion, type: item, at: board}
  - {name: carrot, type: item, at: pantry}
init:
  - hands-empty arm
  - hands-empty chef
  - apron-on chef
  - board board
  - stove stove
goal:
  - chopped onion
  - cooked carrot
state:
  agents:
    chef: {knowledge: 1}
