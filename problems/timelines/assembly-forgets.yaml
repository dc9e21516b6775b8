# In the assembly scenario, the human forgets how the product goes together
# right after mounting a first part: knowledge 9, so every later human action
# will very likely fail. With the model the robot takes over the rest.
events:
  - after: {agent: human, action: mount}
    agent: human
    knowledge: 9
