# In the assembly scenario, one second in, the human forgets how the product
# goes together: knowledge 9, so every human action from then on fails with
# probability 0.9 (the pick already under way included: an action's outcome
# follows the state at its end). With the model the robot takes over the
# rest of the work; without it the human keeps being given the cover.
events:
  - at: 1.0
    agent: human
    knowledge: 9
