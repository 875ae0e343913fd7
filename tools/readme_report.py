#!/usr/bin/env python3
"""Copies the committed report into README.md between its markers.

`python3 tools/readme_report.py` after `worldproj report --update` and
`python3 tools/measure.py`: the still table (report/filters.md, whole), the motion summary
(report/motion.md: the default swept filter, the still frame and 32 sub-frames per case, then
the goals) and the whole-process figures (report/measure.md, without its title) replace what
README holds between `<!-- report:still -->` / `<!-- report:motion -->` /
`<!-- report:measure -->` and the matching `<!-- end -->`; report/objects.md and
report/worlds.md and report/keys.md go whole between `<!-- report:objects -->` /
`<!-- report:worlds -->` / `<!-- report:keys -->` and their `<!-- end -->`.
"""
import pathlib
import re

root = pathlib.Path(__file__).resolve().parent.parent
readme = root / "README.md"
still = (root / "report" / "filters.md").read_text().strip()
# README holds it under its own "## Speed against error": drop the title, demote headings.
still = "\n".join(
    "#" + l if l.startswith("#") else l
    for l in still.splitlines()
    if not l.startswith("# ")
).strip()
motion = (root / "report" / "motion.md").read_text()

# The motion summary: table header, the rows worth quoting, the notes and the goals.
lines = motion.splitlines()
keep = ("| swept ewa |", "| still ewa (no blur) |", "| 32 sub-frames, bilinear |",
        "| 32 sub-frames, ewa |")
table = [l for l in lines if l.startswith("| motion |") or l.startswith("| --- |")]
table += [l for l in lines if l.startswith("|") and any(k in l for k in keep)]
intro = next(l for l in lines if l.startswith("Box shutter"))
fastest = next(l for l in lines if l.startswith("The fastest pixel"))
goals = motion[motion.index("### Motion goals, as measured"):].strip()
goals = goals.replace("### Motion goals, as measured", "#### Motion goals, as measured")
summary = "\n".join([intro, "", *table, "", fastest, "", goals])


def put(text, tag, body):
    start, end = f"<!-- report:{tag} -->", "<!-- end -->"
    i = text.index(start) + len(start)
    j = text.index(end, i)
    return text[:i] + "\n" + body + "\n" + text[j:]


measure = (root / "report" / "measure.md").read_text().strip()
measure = "\n".join(l for l in measure.splitlines() if not l.startswith("# ")).strip()

# The objects section (report/objects.md), whole, its headings demoted under README's own.
objects = (root / "report" / "objects.md").read_text().strip()
objects = "\n".join(
    "##" + l if l.startswith("## ") else l
    for l in objects.splitlines()
    if not l.startswith("# ")
).strip()

# The worlds section (report/worlds.md), the same way.
worlds = (root / "report" / "worlds.md").read_text().strip()
worlds = "\n".join(
    "##" + l if l.startswith("## ") else l
    for l in worlds.splitlines()
    if not l.startswith("# ")
).strip()

# The diffuse keys section (report/keys.md), the same way; its plot lies under report/.
keys = (root / "report" / "keys.md").read_text().strip()
keys = "\n".join(
    "##" + l if l.startswith("## ") else l
    for l in keys.splitlines()
    if not l.startswith("# ")
).strip().replace("](keys.png)", "](report/keys.png)")

# The farm figures (report/farm.md, from tools/farm_overhead.py), without the title.
farm = (root / "report" / "farm.md").read_text().strip()
farm = "\n".join(l for l in farm.splitlines() if not l.startswith("# ")).strip()

text = readme.read_text()
text = put(text, "farm", farm)
text = put(text, "keys", keys)
text = put(text, "objects", objects)
text = put(text, "worlds", worlds)
text = put(text, "still", still)
text = put(text, "motion", summary)
text = put(text, "measure", measure)
readme.write_text(text)
print("README.md: report blocks updated")
