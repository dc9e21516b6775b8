# Right after the human grasps the blue box, the human's motivation drops to 6:
# every human action now fails with probability 0.6. In paper-interact the
# robot can encourage the human (motivation back to 0) instead of taking the
# box over.
events:
  - after: {agent: human, action: grasp}
    agent: human
    motivation: 6
