"""SELECTOR: one clamp and one grip that work together.

As in the thesis (§5.2): take the best practical clamp first, then the best practical
grip that does not interfere with it.  Best = highest score; ties go to the lower
candidate id, so results are reproducible.  Interference is checked by a function the
caller passes (the thesis' shared-face test, plus geometry when poses exist).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

from .constraints import Evaluation
from .score import Score, score_key

__all__ = ["Selection", "select", "rank", "Ranking", "score_key"]

STATUSES = ("ok", "no_clamp", "no_grip", "no_handover")


@dataclass(frozen=True)
class Selection:
    """status : ``ok``, ``no_clamp``, ``no_grip`` or ``no_handover`` (practical grips
        and practical clamps exist, but no grip can hand the part over into a clamp).
    clamp, grip : candidate ids (None when not selected or no such device).
    pick_grip : with ``no_handover``, the best practical grip on its own (it can pick
        the part from the table, but not leave it in the vise).
    suggestions : with ``no_handover``, measured changes that would make it work.
    reasons : why, in words.
    skipped : (grip id, why) for the better grips passed over because they interfere
        with the chosen clamp.
    skipped_clamps : (clamp id, why) for the better clamps passed over because no
        practical grip works with them.
    """

    status: str
    clamp: int | None
    grip: int | None
    reasons: tuple[str, ...]
    skipped: tuple[tuple[int, str], ...] = ()
    clamp_pose: int | None = None
    grip_pose: int | None = None
    skipped_clamps: tuple[tuple[int, str], ...] = ()
    pick_grip: int | None = None
    pick_grip_pose: int | None = None
    suggestions: tuple[str, ...] = ()


def rank(evaluations: Sequence[Evaluation], scores: Mapping[int, Score]) -> list[Evaluation]:
    """The practical evaluations, best first (score descending, then id ascending)."""
    practical = [e for e in evaluations if e.practical]
    return sorted(practical, key=lambda e: (-score_key(scores[e.candidate].value), e.candidate))


class Ranking:
    """Practical evaluations in exact score order, completing pending ones lazily.

    evaluations : one per candidate; pending ones (coarse filters passed, geometry not
        run) are completed by ``complete`` only when their ``bound`` (an upper bound on
        their score) could put them next in the order.
    score_of : Score of a completed practical evaluation.

    This is best-first search: a heap holds the bounds of pending candidates and the
    scores of practical ones; popping a bound completes that candidate and pushes its
    real score (if practical).  With admissible bounds the order is exactly the order
    a full evaluation would give, ties by candidate id, while candidates whose bound
    is below the selection are never posed.
    """

    def __init__(self, evaluations: Sequence[Evaluation], score_of: Callable[[Evaluation], Score],
                 bound_of: Callable[[Evaluation], float], complete: Callable[[Evaluation], Evaluation]):
        import heapq

        self._heapq = heapq
        self._evals = {e.candidate: e for e in evaluations}
        self._order = [e.candidate for e in evaluations]
        self._score_of = score_of
        self._complete = complete
        self.scores: dict[int, Score] = {}
        self.bounds: dict[int, float] = {}
        self._heap: list = []
        self._ranked: list[Evaluation] = []
        for e in evaluations:
            if e.pending:
                b = float(bound_of(e))
                self.bounds[e.candidate] = b
                self._heap.append((-score_key(b), e.candidate, 0))
            elif e.practical:
                sc = score_of(e)
                self.scores[e.candidate] = sc
                self._heap.append((-score_key(sc.value), e.candidate, 1))
        heapq.heapify(self._heap)

    def _advance(self) -> bool:
        heap = self._heap
        while heap:
            _, cid, kind = self._heapq.heappop(heap)
            if kind == 1:
                self._ranked.append(self._evals[cid])
                return True
            done = self._complete(self._evals[cid])
            self._evals[cid] = done
            if done.practical:
                sc = self._score_of(done)
                self.scores[cid] = sc
                self._heapq.heappush(heap, (-score_key(sc.value), cid, 1))
        return False

    def __iter__(self):
        i = 0
        while True:
            if i < len(self._ranked):
                yield self._ranked[i]
                i += 1
            elif not self._advance():
                return

    @property
    def exhausted(self) -> bool:
        """True when every candidate has been completed and ranked."""
        return not self._heap

    def extend_poses(self, extra: Mapping[int, Sequence]) -> None:
        """Append poses found later (e.g. re-posed for the hand-over) to evaluations."""
        import dataclasses

        for cid, poses in extra.items():
            ev = self._evals[cid]
            details = dict(ev.details)
            details["handover_poses"] = len(poses)
            self._evals[cid] = dataclasses.replace(ev, poses=tuple(ev.poses) + tuple(poses), details=details)

    def evaluations(self) -> list[Evaluation]:
        """Every evaluation, in candidate order: completed, or still pending."""
        return [self._evals[c] for c in self._order]

    def count(self) -> str:
        """How many practical ones there are, as far as known: '3' or 'at least 3'."""
        n = len(self._ranked) + sum(1 for entry in self._heap if entry[2] == 1)
        return str(n) if all(entry[2] == 1 for entry in self._heap) else f"at least {n}"


def _grips_tried(rg: Ranking, cap: int | None) -> str:
    """'3 practical grip(s)' when all were tried, else 'the best 16 practical grips (…)'."""
    if rg.exhausted and (cap is None or len(rg._ranked) <= cap):
        return f"{rg.count()} practical grip(s)"
    return f"the best {cap} practical grips (best-first posing; --posing all tries every one)"


def _as_ranking(evaluations, scores) -> "Ranking | None":
    if evaluations is None:
        return None
    if isinstance(evaluations, Ranking):
        return evaluations
    return Ranking(evaluations, lambda e: scores[e.candidate], lambda e: scores[e.candidate].value, lambda e: e)


def _failure_summary(evaluations: Sequence[Evaluation]) -> str:
    counts: dict[str, int] = {}
    for e in evaluations:
        for code in e.codes:
            counts[code] = counts.get(code, 0) + 1
    if not evaluations:
        return "there are no candidates"
    return ", ".join(f"{n}× {code}" for code, n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))


#: how many of the best practical clamps are tried before giving up on finding a grip
#: that works with one of them
MAX_CLAMPS_TRIED = 8
#: with best-first posing, how many of the best practical grips are tried against each
#: clamp (an exhaustive ranking tries them all)
MAX_GRIPS_PER_CLAMP = 16


def select(
    grips,
    clamps,
    grip_scores: Mapping[int, Score] | None,
    clamp_scores: Mapping[int, Score] | None,
    interferes: Callable[[Evaluation, Evaluation], tuple[str | None, int | None, int | None]],
) -> Selection:
    """Choose (clamp, grip): clamp first, as in the thesis.

    ``grips`` / ``clamps``: a :class:`Ranking`, or a sequence of evaluations with their
    scores in ``grip_scores`` / ``clamp_scores``; None when that device is absent.

    The best practical clamp is kept if some practical grip does not interfere with
    it; then the best such grip is taken.  When no grip works with the best clamp, the
    next clamps are tried in rank order (the thesis' other option, §5.2), up to
    MAX_CLAMPS_TRIED; the clamps passed over are reported with why.

    ``interferes(grip, clamp)`` returns ``(why, grip_pose, clamp_pose)``: why the two
    conflict (None if they do not) and, when they do not, the indices of the pose pair
    that works together (None where a device has no poses).
    """
    from itertools import islice

    rg = _as_ranking(grips, grip_scores)
    rc = _as_ranking(clamps, clamp_scores)
    reasons: list[str] = []
    first_c = next(iter(rc), None) if rc is not None else None
    if rc is not None and first_c is None:
        evals = rc.evaluations()
        n = len(evals)
        reasons.append(f"no practical clamp among {n} candidate{'s' if n != 1 else ''} ({_failure_summary(evals)})")
        if rg is not None:
            best = next(iter(rg), None)
            if best is not None:
                reasons.append(f"the best grip alone would be #{best.candidate}")
        return Selection(status="no_clamp", clamp=None, grip=None, reasons=tuple(reasons))
    if rg is None:
        reasons.append(f"clamp #{first_c.candidate}: the best of {rc.count()} practical clamp(s)")
        return Selection(status="ok", clamp=first_c.candidate, grip=None, reasons=tuple(reasons),
                         clamp_pose=0 if first_c.poses else None)
    first_g = next(iter(rg), None)
    if first_g is None:
        evals = rg.evaluations()
        n = len(evals)
        if first_c is not None:
            reasons.append(f"clamp #{first_c.candidate}: the best of {rc.count()} practical clamp(s)")
        reasons.append(f"no practical grip among {n} candidate{'s' if n != 1 else ''} ({_failure_summary(evals)})")
        return Selection(status="no_grip", clamp=first_c.candidate if first_c else None, grip=None,
                         reasons=tuple(reasons), clamp_pose=(0 if first_c is not None and first_c.poses else None))
    if rc is None:
        reasons.append(f"grip #{first_g.candidate}: the best of {rg.count()} practical grip(s)")
        return Selection(status="ok", clamp=None, grip=first_g.candidate, reasons=tuple(reasons),
                         grip_pose=0 if first_g.poses else None)
    passed_over: list[tuple[int, str]] = []
    first_skipped: list[tuple[int, str]] = []
    tried = 0
    per_clamp = None if rg.exhausted else MAX_GRIPS_PER_CLAMP
    for rank_c, c in enumerate(islice(rc, MAX_CLAMPS_TRIED)):
        tried += 1
        skipped: list[tuple[int, str]] = []
        for g in islice(rg, per_clamp):
            why, gp, cp = interferes(g, c)
            if why is None:
                if rank_c == 0:
                    reasons.append(f"clamp #{c.candidate}: the best of {rc.count()} practical clamp(s)")
                else:
                    reasons.append(f"clamp #{c.candidate}: the best practical clamp that a grip works with "
                                   f"(rank {rank_c + 1}; the better ones interfere with every practical grip)")
                reasons.append(f"grip #{g.candidate}: the best of {rg.count()} practical grip(s) that does not "
                               f"interfere with clamp #{c.candidate}")
                return Selection(status="ok", clamp=c.candidate, grip=g.candidate, reasons=tuple(reasons),
                                 skipped=tuple(skipped), clamp_pose=cp, grip_pose=gp,
                                 skipped_clamps=tuple(passed_over))
            skipped.append((g.candidate, why))
        if rank_c == 0:
            first_skipped = skipped
        passed_over.append((c.candidate, f"all {_grips_tried(rg, per_clamp)} interfere with it"))
    reasons.append(f"clamp #{first_c.candidate}: the best of {rc.count()} practical clamp(s)")
    reasons.append(f"grip #{first_g.candidate}: the best of {rg.count()} practical grip(s) on its own")
    reasons.append(f"no hand-over: all {_grips_tried(rg, per_clamp)} interfere with clamp #{first_c.candidate}"
                   + (f" and with the next {tried - 1} clamp(s)" if tried > 1 else ""))
    return Selection(status="no_handover", clamp=first_c.candidate, grip=None, reasons=tuple(reasons),
                     skipped=tuple(first_skipped), clamp_pose=0 if first_c.poses else None,
                     skipped_clamps=tuple(passed_over), pick_grip=first_g.candidate,
                     pick_grip_pose=0 if first_g.poses else None)
