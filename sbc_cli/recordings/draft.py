"""A drafted mapping: candidate topics for each quantity, every guess commented as a guess.

`draft_mapping(inspection)` turns what `sbc_cli.recordings.inspect` found in
a recording into the text of a mapping file (docs/mapping.md): for each
quantity the best candidate among the recording's fields by kind (a
position, a velocity, a number), the topic's and field's names, and
magnitudes (units); a tf chain for the tip when the pose is only on `/tf`;
the control clock; approach rules from the texts seen on string topics;
metadata from JSON keys and metadata records. Every line that sets a value
carries a comment saying it is a GUESS and why, or what to CHECK that the
recording cannot tell (a tool offset, a device frame, a scale); the other
candidates are listed. The draft is a starting point, never read without
the user's edits. This module writes text; it reads nothing itself.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any

from sbc_cli.recordings.inspect import Inspection, TopicInfo
from sbc_cli.recordings.mapping import METADATA_KEYS, QUANTITIES

__all__ = ["draft_mapping"]

NAMES: dict[str, tuple[str, ...]] = {
    "tip": ("tip", "tool", "ee", "effector", "flange", "cp", "cartesian", "arm", "pose"),
    "true_target": ("target", "goal", "bolt", "true"),
    "nominal_target": ("nominal", "perceived", "believed", "estimated"),
    "alpha": ("alpha", "arbitration", "weight", "share", "blend"),
    "human_input": ("human", "operator", "joy", "device", "haptic", "stylus", "phantom", "omni",
                    "user", "teleop", "master"),
    "robot_input": ("robot", "assist", "auto", "autonomy", "agent"),
    "command": ("cmd", "command", "final", "blended", "output"),
}
"""Words in a topic's or field's name that point to each quantity."""
_NOT = {"tip": ("target", "goal", "nominal", "bolt"), "true_target": ("nominal",),
        "robot_input": ("operator", "human", "joy"), "command": ("robot", "assist", "human"),
        "human_input": ("robot", "assist")}
_POSITION = ("position", "point", "translation", "pos")
_VELOCITY = ("linear", "velocity", "vel", "twist", "cv", "axes")
_KIND = {"position": "position", "velocity": "velocity", "scalar": "number"}


@dataclass
class _Cand:
    topic: TopicInfo
    field: str | list[str]
    kind: str  # position, velocity, vector, number
    largest: float | None
    words: str

    @property
    def key(self) -> tuple[str, str]:
        return self.topic.topic, json.dumps(self.field)


def _words(text: str) -> set[str]:
    return set(re.split(r"[^a-z0-9]+", text.lower())) - {""}


def _candidates(ins: Inspection) -> list[_Cand]:
    out = []
    for t in ins.topics:
        if t.problem or not t.count or t.frames:  # a tf topic is read as a chain (below)
            continue
        for f in t.fields:
            leaf = f.path.split(".")[-1]
            words = f"{t.topic} {f.path}"
            if f.kind == "3-vector":
                kind = "position" if leaf in _POSITION or "position" in f.path else \
                    "velocity" if any(w in _VELOCITY for w in _words(f.path)) else "vector"
                out.append(_Cand(t, f.path, kind, f.largest, words))
            elif f.kind == "list of numbers" and leaf == "axes":
                out.append(_Cand(t, [f"{f.path}[{k}]" for k in range(3)], "velocity",
                                 f.largest, words))
            elif f.kind == "number" and "stamp" not in f.path:
                out.append(_Cand(t, f.path, "number", f.largest, words))
    return out


def _score(c: _Cand, quantity: str) -> int:
    want = _KIND[QUANTITIES[quantity][0]]
    if c.kind != want and not (c.kind == "vector" and want != "number"):
        return -1
    words = _words(c.words)
    score = 1 + 2 * (c.kind == want) + 3 * len(words & set(NAMES[quantity]))
    score -= 5 * len(words & set(_NOT.get(quantity, ())))
    if quantity == "alpha" and len(words & set(NAMES["alpha"])) == 0:
        score -= 2
    return score


def _assign(cands: list[_Cand]) -> dict[str, tuple[_Cand, list[_Cand]]]:
    """The best candidate per quantity (each used once), and the runners-up."""
    scored = sorted(((_score(c, q), q, k) for q in NAMES for k, c in enumerate(cands)
                     if _score(c, q) > 1), key=lambda s: -s[0])
    chosen: dict[str, _Cand] = {}
    used: set[tuple[str, str]] = set()
    for _s, q, k in scored:
        c = cands[k]
        if q in chosen or c.key in used:
            continue
        chosen[q] = c
        used.add(c.key)
    out = {}
    for q, c in chosen.items():
        others = [cands[k] for s, q2, k in scored if q2 == q and cands[k] is not c][:3]
        out[q] = (c, others)
    return out


def _line(key: str, value: Any, note: str) -> str:
    text = f"{key} = {_toml(value)}"
    return f"{text:<44} # {note}"


def _toml(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + " }"
    return repr(v)


def _units(c: _Cand) -> tuple[str, str]:
    big = c.largest or 0.0
    if c.kind == "position":
        return ("mm", f"GUESS: values up to {big:.4g} look like millimetres") if big > 5 else \
            ("m", f"GUESS: values up to {big:.3g} look like metres")
    if isinstance(c.field, list):
        return "m/s", "CHECK: joystick axes have no unit; [frames.joy].scale turns them into m/s"
    return ("mm/s", f"GUESS: speeds up to {big:.4g} look like mm/s") if big > 3 else \
        ("m/s", f"GUESS: speeds up to {big:.3g} look like m/s")


def _quantity(q: str, c: _Cand, others: list[_Cand]) -> list[str]:
    t = c.topic
    out = [f"[quantities.{q}]"]
    why = f"GUESS: {t.type}, {t.count} messages" + (f" at {t.rate_hz:.3g} Hz" if t.rate_hz
                                                     else "")
    out.append(_line("topic", t.topic, why))
    out.append(_line("field", c.field, f"GUESS: a {c.kind} field" if c.kind != "vector"
                     else "GUESS: a 3-vector field"))
    if q != "alpha":
        unit, note = _units(c)
        out.append(_line("units", unit, note))
    if isinstance(c.field, list):
        out.append(_line("frame", "joy", "CHECK: the joystick's axes in base coordinates and "
                                         "its scale, [frames.joy] above"))
    if any(f.path == "header.stamp" for f in t.fields):
        out.append(_line("stamp", "header.stamp", "GUESS: the message has a header; its "
                                                  "stamp is the sample time"))
    if q == "tip" and isinstance(c.field, str) and c.field.endswith(".position"):
        parent = c.field.rsplit(".", 1)[0]
        if any(f.path == f"{parent}.orientation" for f in t.fields):
            out.append(_line("orientation", f"{parent}.orientation",
                             "GUESS: the pose's orientation, for tool_offset"))
            out.append("# tool_offset = [0.0, 0.0, 0.0]             # CHECK: the tool tip in "
                       "the pose's own frame (m), if the pose is the flange's")
    if others:
        out.append("# other candidates: " + ", ".join(
            f"{o.topic.topic} {o.field if isinstance(o.field, str) else o.field[0]}"
            for o in others))
    return out + [""]


def _tf_chain(ins: Inspection) -> tuple[str, str] | None:
    """(chain, why) for the tip from the tf topics: from a root down to the frame whose name
    looks most like a tool tip."""
    links = [link for t in ins.topics if t.frames for link in t.frames]
    if not links:
        return None
    parent = {c.lstrip("/"): p.lstrip("/") for p, c in links}
    best = max(parent, key=lambda f: (len(_words(f) & set(NAMES["tip"])),
                                      f not in parent.values(), f))
    if not _words(best) & set(NAMES["tip"]) and best in parent.values():
        return None
    chain, frame = [best], best
    while frame in parent and len(chain) <= len(parent):
        frame = parent[frame]
        chain.append(frame)
    others = sorted(set(parent) - set(chain))
    return (" -> ".join(reversed(chain)),
            "GUESS: the tf tree's frame that looks most like the tool tip, from its root"
            + (f"; other frames there: {', '.join(others[:8])}" if others else ""))


def _approach(ins: Inspection) -> list[str]:
    """[approach] from the texts of a string topic whose events look like starts and ends."""
    for t in ins.topics:
        events = t.json_keys.get("event") if t.json_keys else None
        words = events or [w.split()[0] for w in t.texts if w.split()]
        start = next((w for w in words if re.search(r"start|begin", w, re.I)), None)
        if start is None:
            continue
        rest = [w for w in dict.fromkeys(words) if w != start]
        out = ["[approach]", _line("topic", t.topic, f"GUESS: {t.type} whose texts start "
                                                     f"with {start!r}")]
        if events:
            out.append(_line("json", True, "GUESS: its texts are JSON objects with an event key"))
        out.append(_line("start", start, "GUESS: the text that starts an approach"))
        end = next((w for w in rest if re.search(r"end|stop|finish|done", w, re.I)), None)
        if end is not None:
            out.append(_line("end", end, "GUESS: the text that ends one; CHECK that every "
                                         f"approach ends with it (seen: {', '.join(rest)})"))
        elif rest:
            alt = "|".join(re.escape(w) for w in rest)
            out.append(_line("end_pattern", f"^(?P<outcome>{alt})",
                             "GUESS: every other first word ends an approach"))
        else:
            out.append("# end = \"...\"                               # CHECK: no text that "
                       "could end an approach was seen")
        return out + [""]
    return ["# [approach]                                # CHECK: no string topic with "
            "start events; approaches are then segmented on changes of the true target", ""]


def _metadata(ins: Inspection) -> list[str]:
    out: list[str] = []
    for t in ins.topics:
        for key in t.json_keys:
            if key in METADATA_KEYS and not any(line.startswith(f"{key} =") for line in out):
                seen = ", ".join(t.json_keys[key][:3])
                out.append(_line(key, {"topic": t.topic, "json": key},
                                 f"GUESS: JSON key of {t.topic} (seen: {seen})"))
    for name, keys in ins.metadata.items():
        for key in keys:
            if key in METADATA_KEYS and not any(line.startswith(f"{key} =") for line in out):
                out.append(_line(key, {"record": name, "key": key},
                                 f"GUESS: key of the metadata record {name!r}"))
    out.append("# success_radius = 0.01                     # CHECK: your study's success "
               "radius (m); else the config's trial.success_radius")
    return ["[metadata]", *out, ""]


def _clock(ins: Inspection, chosen: dict[str, tuple[_Cand, list[_Cand]]]) -> list[str]:
    if "alpha" in chosen:
        t = chosen["alpha"][0].topic
        return ["[clock]", _line("topic", t.topic, "GUESS: alpha's topic; CHECK it is the one "
                                                   "the arbitration node publishes last in "
                                                   "each cycle"), ""]
    tip = chosen.get("tip")
    rate = round(tip[0].topic.rate_hz) if tip and tip[0].topic.rate_hz else 100
    return ["[clock]", _line("rate_hz", rate, "GUESS: the tip topic's rate; no alpha topic "
                                              "was found"), ""]


def draft_mapping(ins: Inspection) -> str:
    """The text of a drafted mapping for the recording `ins` describes (module docstring)."""
    chosen = _assign(_candidates(ins))
    tf = _tf_chain(ins)
    lines = [f"# Mapping drafted by `sbc inspect --mapping-draft` from {ins.path}",
             f"# ({ins.storage}, {len(ins.topics)} topics). Every value is a GUESS from the",
             "# topics' types, names and magnitudes, or marks what to CHECK: read each against",
             "# your set-up (docs/mapping.md), then run sbc metrics with --mapping.", ""]
    bad = [t for t in ins.topics if t.problem]
    lines += [f"# not decoded, so not considered: {t.topic} ({t.problem})" for t in bad]
    lines += ["[mapping]", _line("name", f"draft for {ins.path.name}", "GUESS: any name "
                                 "(the mapping column)"), _line("version", 1, "the format "
                                                                "version of docs/mapping.md"),
              "", *_clock(ins, chosen)]
    if any(isinstance(c.field, list) for c, _ in chosen.values()):
        lines += ["[frames.joy]", _line("scale", 1.0, "CHECK: m/s per unit of a joystick axis "
                                        "(and add rotation if its axes are not the base's)"),
                  ""]
    tip = chosen.get("tip")
    if tf is not None and (tip is None or "tf" in _words(tip[0].topic.topic)
                           or not _words(tip[0].words) & set(NAMES["tip"])):
        chosen.pop("tip", None)
        lines += ["[quantities.tip]", _line("tf", tf[0], tf[1]), ""]
    for q in QUANTITIES:
        if q in chosen:
            lines += _quantity(q, *chosen[q])
        elif not (q == "tip" and tf is not None):
            need = "needed" if QUANTITIES[q][1] else "optional"
            lines += [f"# [quantities.{q}]", f"# CHECK: no candidate found ({need}; "
                      "docs/mapping.md, Quantities)", ""]
    lines += _approach(ins) + _metadata(ins)
    return "\n".join(lines).rstrip() + "\n"
