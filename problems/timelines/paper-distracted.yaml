# The paper's illustrative example (its Fig. 4): right after the human grasps
# the blue box, the human can no longer reach wp5, so the move there that the
# plan assigns next would fail.
#
# The paper calls this distraction (motivation). Under the outcome model a
# human at motivation 10 would also fail the `place` the paper then assigns
# (motivation counts for every action), so the event raises the human's
# capacity at wp5 instead: only actions at wp5 (the move there, a place
# there) become certain failures, and placing the box where the human stands
# stays as likely to succeed as before.
events:
  - after: {agent: human, action: grasp}
    agent: human
    capacity: {wp5: 10}
