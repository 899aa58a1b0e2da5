"""Robot data shared by the tests of the sensitivity, tolerance, trajectory and report modules."""

import json

#: A chain with a prismatic joint between two revolute ones (the "other robot" of these tests).
RPR_ROBOT = {
    "name": "rpr-test",
    "title": "RPR test chain",
    "parameters": {"h": 300.0, "a": 120.0, "t": 80.0},
    "joints": [
        {"type": "revolute", "axis": "z", "origin": [0, 0, "h"]},
        {"type": "prismatic", "axis": "x", "origin": [0, 0, 0], "rpy": [0, 90, 0]},
        {"type": "revolute", "axis": [0, 0.6, 0.8], "origin": ["a", 0, 10]},
    ],
    "tool": {"origin": [0, 0, "t"], "rpy": [10, 0, 0]},
    "example": {
        "q": [30, 150, -40],
        "qd": [60, 200, 90],
        "qdd": [20, -100, 45],
        "dq": [0.1, 0.05, -0.2],
        "errors": {"dh": 0.08, "da": -0.12, "dt": 0.05},
    },
    "tolerances": {"dq1": 0.05, "dq2": {"sigma": 0.02}, "dh": 0.1},
}


def toml_text(data: dict) -> str:
    """Robot data as TOML text (only the shapes used in these tests)."""

    def value(v):
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        return repr(v)

    lines = [f"name = {value(data['name'])}", f"title = {value(data.get('title', data['name']))}", "[parameters]"]
    lines += [f"{k} = {value(v)}" for k, v in data["parameters"].items()]
    for joint in data["joints"]:
        lines.append("[[joints]]")
        lines += [f"{k} = {value(v)}" for k, v in joint.items()]
    lines.append("[tool]")
    lines += [f"{k} = {value(v)}" for k, v in data["tool"].items()]
    lines.append("[example]")
    lines += [f"{k} = {value(v)}" for k, v in data["example"].items() if k != "errors"]
    lines.append("[example.errors]")
    lines += [f"{k} = {value(v)}" for k, v in data["example"]["errors"].items()]
    if "tolerances" in data:
        lines.append("[tolerances]")
        lines += [f"{k} = {value(v)}" for k, v in data["tolerances"].items()]
    return "\n".join(lines) + "\n"
