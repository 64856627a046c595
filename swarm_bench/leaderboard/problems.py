"""Problems of a leaderboard folder and the reports that list them (``validate``, ``verify``).

A :class:`Problem` is one row: where (a JSON path into ``submission.json`` or a file path
relative to the folder), what is wrong, and the fix. :class:`Problems` collects them with
two bounds, so no hostile folder can make a report large: every field is one line of at
most :data:`MAX_PROBLEM_TEXT` characters, and at most :data:`MAX_PROBLEMS` rows are kept per
folder, the rest counted in one last row "... and N more problems" (20,000 stray files
under ``params/`` gave a 3.6 MB report of 40,002 lines before).
"""

from __future__ import annotations

import dataclasses
import json
import re
from typing import Any

_IDENT_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
#: Most problems listed for one folder; the rest are counted in one row.
MAX_PROBLEMS = 300



@dataclasses.dataclass(frozen=True)
class Problem:
    """One problem of a submission.

    ``where``: a JSON path into submission.json (``$.results["catmouse-grid-v0"].env_steps``)
    or a file path relative to the submission folder (``.`` = the folder itself);
    ``problem``: what is wrong; ``fix``: how to fix it.
    """

    where: str
    problem: str
    fix: str

    def to_dict(self) -> dict[str, str]:
        """Plain dict (for ``--json``)."""
        return dataclasses.asdict(self)


#: Longest text of one field of a :class:`Problem`: submitted strings are quoted in problems,
#: and a 1 MB board name must not become a 1 MB report line.
MAX_PROBLEM_TEXT = 400


def one_line(text: str, limit: int = MAX_PROBLEM_TEXT) -> str:
    """``text`` on one line (line breaks shown as ``\\n``), cut to ``limit`` characters."""
    text = text.replace("\r", "\\r").replace("\n", "\\n")
    return text if len(text) <= limit else text[: limit - 20] + f"... ({len(text)} chars)"


class Problems(list):
    """Collects :class:`Problem` rows (``add(where, problem, fix)``); validate and verify share it.

    Every field is made one line of bounded length (:func:`one_line`); past ``limit`` rows
    (:data:`MAX_PROBLEMS`) further problems are only counted (``dropped``), and
    :meth:`rows` ends with one row saying how many were left out.
    """

    def __init__(self, limit: int = MAX_PROBLEMS) -> None:
        super().__init__()
        self.limit = limit
        self.dropped = 0

    def add(self, where: str, problem: str, fix: str) -> None:
        """Add one problem (counted only, once ``limit`` rows are listed)."""
        if len(self) >= self.limit:
            self.dropped += 1
            return
        self.append(Problem(one_line(where), one_line(problem), one_line(fix, 2 * MAX_PROBLEM_TEXT)))

    def rows(self) -> list[Problem]:
        """The listed problems, then "... and N more problems" when some were left out."""
        out = list(self)
        if self.dropped:
            out.append(Problem(".", f"... and {self.dropped} more problems (not listed)",
                               "fix the problems listed, then validate again to see the rest"))
        return out


def child(where: str, key: Any) -> str:
    """The JSON path of ``key`` (an index or a key) under path ``where``: ``$.a[2]``, ``$["a b"]``."""
    if isinstance(key, int):
        return f"{where}[{key}]"
    return f"{where}.{key}" if _IDENT_RE.match(key) else f"{where}[{json.dumps(key)}]"



def report_json(reports: dict[str, list[Problem]]) -> dict[str, Any]:
    """Machine-readable report: ``{"valid", "submissions": {folder: {"valid", "problems"}}}``."""
    return {"format": "swarm-bench-validation-v1",
            "valid": all(not p for p in reports.values()),
            "submissions": {k: {"valid": not v, "problems": [x.to_dict() for x in v]}
                            for k, v in reports.items()}}


def format_report(reports: dict[str, list[Problem]]) -> str:
    """Human-readable report: problems grouped per submission, then a summary line."""
    lines = []
    for folder, problems in reports.items():
        if not problems:
            lines.append(f"{folder}: valid")
            continue
        lines.append(f"{folder}: {len(problems)} problem(s)")
        for p in problems:
            lines.append(f"  - {p.where}: {p.problem}")
            lines.append(f"    fix: {p.fix}")
    bad = sum(1 for v in reports.values() if v)
    lines.append(f"{len(reports)} submission(s) checked, {bad} invalid")
    return "\n".join(lines)
