"""Who may say what on a board: tiers from maintainer pins, and duplicate entries.

Threat model (``docs/leaderboard.md``, "What the board guarantees"): a submitter
controls every byte of their submission folder, including any ``verification.json``
in it, and knows the public evaluation keys; they do not control the board file
(``leaderboard/boards/<name>.toml``, changed only by maintainers) nor the held-out
secret. So a tier is never read from the submission: it comes from the board's
``[[pinned]]`` tables, which bind a folder to the sha256 of its ``submission.json``
(itself pinning every parameter file by sha256) and of the ``verification.json`` the
maintainers' ``verify`` wrote. Checking a pin needs no secret, so any public rebuild
(CI, a fork) reproduces the published tiers exactly.

:func:`check_pin` is shared by ``validate`` (its findings are problems) and ``build``
(they become notes and the entry is demoted to ``reported``); entries that copy another
entry's parameters or returns are found by :mod:`.duplicates`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json

from swarm_bench.leaderboard.board import Board

#: Tiers, best-checked first; the first two are ranked, "reported" claims are listed apart.
TIERS = ("baseline", "verified", "reported")
RANKED_TIERS = ("baseline", "verified")
#: ``format`` of the verification records ``verify`` writes.
VERIFICATION_FORMAT = "swarm-bench-verification-v1"

_UNPINNED_FIX = ("delete verification.json: the verified tier is granted only by the maintainers, who "
                 "run 'swarm-bench leaderboard verify' themselves and pin the result in the board file "
                 "(ask for verification in your pull request)")


def sha256_hex(data: bytes) -> str:
    """Lowercase hex SHA-256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


@dataclasses.dataclass(frozen=True)
class Finding:
    """Why a folder does not get (or keep) a tier: ``where`` (file), ``problem``, ``fix``."""

    where: str
    problem: str
    fix: str


def check_pin(folder: str, board: Board, submission_bytes: bytes,
              verification_bytes: bytes | None) -> tuple[str, list[Finding]]:
    """``(tier, findings)`` of submission folder ``folder`` on ``board``.

    The tier is the pin's (``baseline``/``verified``) when ``board`` pins ``folder``, the
    sha256 of ``submission_bytes`` equals the pinned one, and the verification record (if
    the pin names one) is present, hashes to the pin and, for ``verified``, says
    ``status: verified`` for this very submission. Otherwise ``reported``. ``findings``
    lists every reason a tier was refused, and a verification record in an unpinned
    folder (never trusted: anyone can write one).
    """
    pin = board.pin(folder)
    if pin is None:
        if verification_bytes is None:
            return "reported", []
        return "reported", [Finding("verification.json", "is not accepted from a submitter: board "
                                    f"{board.name} pins no verification for {folder}", _UNPINNED_FIX)]
    found: list[Finding] = []
    got = sha256_hex(submission_bytes)
    if got != pin.submission_sha256:
        found.append(Finding("submission.json", f"sha256 is {got}, but board {board.name} pins "
                             f"{pin.submission_sha256} for this {pin.tier} entry: it changed since the "
                             "maintainers checked it, so it is no longer a " + pin.tier,
                             "restore the pinned file (git checkout), or submit the change as a new folder"))
    if pin.verification_sha256 is None:
        if verification_bytes is not None:
            found.append(Finding("verification.json", f"board {board.name} pins no verification record "
                                 f"for {folder}", _UNPINNED_FIX))
    elif verification_bytes is None:
        found.append(Finding("verification.json", f"missing, board {board.name} pins one for {folder}",
                             "restore the verification.json the maintainers committed"))
    elif sha256_hex(verification_bytes) != pin.verification_sha256:
        found.append(Finding("verification.json", f"sha256 is {sha256_hex(verification_bytes)}, board "
                             f"{board.name} pins {pin.verification_sha256}",
                             "restore the verification.json the maintainers committed (or re-verify and "
                             "update the pin)"))
    elif pin.tier == "verified" and not _says_verified(verification_bytes, got):
        found.append(Finding("verification.json", "the pinned record does not say status 'verified' for "
                             "this submission.json", "re-run verify; pin only verified records"))
    return ("reported" if found else pin.tier), found


def _says_verified(verification_bytes: bytes, submission_sha: str) -> bool:
    try:
        rec = json.loads(verification_bytes)
    except (UnicodeDecodeError, ValueError, RecursionError):
        return False
    return (isinstance(rec, dict) and rec.get("format") == VERIFICATION_FORMAT
            and rec.get("status") == "verified" and rec.get("submission_sha256") == submission_sha)
