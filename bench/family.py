"""A generated family of paper-like scenarios: B boxes, A agents (one robot, A-1 humans).

Locations wp1..wpL with L = B + 2; box i starts at wp(i+2) and must reach
wp(i+3) (wrapping to wp1); the robot starts at wp1, human j at wp(j+2).
"""

from __future__ import annotations

from pathlib import Path

import yaml


def write_scenario(directory: Path, boxes: int, agents: int) -> Path:
    locations = [f"wp{i}" for i in range(1, boxes + 3)]
    people = [{"name": "robot", "type": "robot", "at": "wp1"}]
    people += [{"name": f"human{j}", "type": "human", "at": locations[(j + 1) % len(locations)]}
               for j in range(1, agents)]
    objects = [{"name": f"box{i}", "type": "box", "at": locations[i + 1]}
               for i in range(1, boxes + 1)]
    goal = [f"at box{i} {locations[(i + 2) % len(locations)]}" for i in range(1, boxes + 1)]
    data = {
        "name": f"family-b{boxes}-a{agents}",
        "domain": str(Path(__file__).resolve().parent.parent / "domains" / "paper"),
        "locations": locations, "agents": people, "objects": objects,
        "init": [f"hand-free {p['name']}" for p in people], "goal": goal,
        "state": {"agents": {p["name"]: {"knowledge": 1} for p in people[1:]}},
    }
    path = directory / f"family-b{boxes}-a{agents}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path
