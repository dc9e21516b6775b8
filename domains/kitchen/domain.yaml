# The kitchen's roles: which of its names mean what hrcplan needs to know.
# Two predicates take only an agent (hands-empty, apron-on), so which one says
# "its hands are free" is declared here; the other roles hrcplan would infer.
roles:
  location: place
  agent_at: agent-at
  object_at: item-at
  holds: carries
  hands_free: hands-empty
