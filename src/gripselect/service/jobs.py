"""The job queue, in the database.

A job is claimed with a lease: one UPDATE that takes the oldest job that is queued, or
running with an expired lease, and sets its owner and ``lease_until``.  On PostgreSQL
the inner SELECT is ``FOR UPDATE SKIP LOCKED`` (workers never wait for each other); on
SQLite every write transaction is ``BEGIN IMMEDIATE`` (one writer at a time, see
:func:`gripselect.service.db.make_engine`), so the claim is a single-writer claim.

A worker renews its lease while it works (:func:`heartbeat`) and finishes a job only
while it still owns it (:func:`complete`, :func:`fail`): the finishing UPDATE names the
owner, so a worker whose lease ran out (and whose job another worker took) cannot
complete the job a second time.  A job claimed ``max_attempts`` times whose lease runs
out again is marked failed with the reason.
"""

from __future__ import annotations

import time

from sqlalchemy import and_, or_, select, update
from sqlalchemy.exc import IntegrityError

from .db import Job

__all__ = ["find", "claimable", "enqueue", "claim", "heartbeat", "complete", "fail", "release", "expire"]


def _dedupe(kind: str, cache_key: str) -> str:
    return cache_key if kind == "plan" else f"{kind}:{cache_key}"


def find(session, *, kind: str, cache_key: str) -> Job | None:
    """The queued, running or done job of this kind and key, if there is one (a read)."""
    return session.scalars(select(Job).where(Job.dedupe == _dedupe(kind, cache_key))).first()


def claimable(session, now: float | None = None) -> bool:
    """Whether a job waits to be claimed (a read: idle workers ask this before they take
    the write lock to claim)."""
    now = time.time() if now is None else now
    q = select(Job.id).where(or_(Job.status == "queued", and_(Job.status == "running", Job.lease_until < now))).limit(1)
    return session.execute(q).first() is not None


def enqueue(session, *, kind: str, revision_id: int, cell_id: int | None, request: dict, settings: dict,
            cache_key: str, max_attempts: int, parent_id: int | None = None) -> tuple[Job, bool]:
    """(the job for this key, whether it is new): a queued, running or done job with the
    same key is returned instead of a second one."""
    dedupe = _dedupe(kind, cache_key)
    existing = session.scalars(select(Job).where(Job.dedupe == dedupe)).first()
    if existing is not None:
        return existing, False
    job = Job(kind=kind, parent_id=parent_id, revision_id=revision_id, cell_id=cell_id, request=request,
              settings=settings, cache_key=cache_key, dedupe=dedupe, status="queued", attempts=0,
              max_attempts=max_attempts)
    session.add(job)
    try:
        session.commit()
    except IntegrityError:  # an equal request made the job first
        session.rollback()
        existing = session.scalars(select(Job).where(Job.dedupe == dedupe)).first()
        if existing is None:
            raise
        return existing, False
    return job, True


def expire(session, now: float | None = None) -> int:
    """Mark failed the running jobs whose lease ran out after their last allowed attempt."""
    now = time.time() if now is None else now
    res = session.execute(
        update(Job)
        .where(Job.status == "running", Job.lease_until < now, Job.attempts >= Job.max_attempts)
        .values(status="failed", dedupe=None, finished=now,
                error=_exhausted_text())
        .execution_options(synchronize_session=False))
    session.commit()
    return res.rowcount or 0


def _exhausted_text() -> str:
    return ("error: the job was claimed the most times allowed and its worker stopped renewing its lease each time "
            "(the worker died or hung); it was not retried again")


def claim(session, owner: str, lease_s: float, now: float | None = None) -> Job | None:
    """Claim the oldest claimable job for ``owner`` for ``lease_s`` seconds; None if there is none."""
    now = time.time() if now is None else now
    expire(session, now)
    pick = (select(Job.id)
            .where(or_(Job.status == "queued",
                       and_(Job.status == "running", Job.lease_until < now, Job.attempts < Job.max_attempts)))
            .order_by(Job.id).limit(1).with_for_update(skip_locked=True).scalar_subquery())
    row = session.execute(
        update(Job).where(Job.id == pick)
        .values(status="running", attempts=Job.attempts + 1, lease_owner=owner, lease_until=now + lease_s, started=now)
        .returning(Job.id)
        .execution_options(synchronize_session=False)).first()
    session.commit()
    if row is None:
        return None
    return session.get(Job, row[0], populate_existing=True)


def heartbeat(session, job_id: int, owner: str, lease_s: float) -> bool:
    """Renew the lease; False if the job is no longer this owner's."""
    res = session.execute(
        update(Job).where(Job.id == job_id, Job.lease_owner == owner, Job.status == "running")
        .values(lease_until=time.time() + lease_s).execution_options(synchronize_session=False))
    session.commit()
    return bool(res.rowcount)


def complete(session, job_id: int, owner: str, plan_json: str | None, selection: str | None) -> bool:
    """Mark the job done if ``owner`` still holds it; False (and nothing changes) otherwise."""
    res = session.execute(
        update(Job).where(Job.id == job_id, Job.lease_owner == owner, Job.status == "running")
        .values(status="done", plan_json=plan_json, selection=selection, error=None, finished=time.time(),
                lease_until=None, completions=Job.completions + 1)
        .execution_options(synchronize_session=False))
    session.commit()
    return bool(res.rowcount)


def fail(session, job_id: int, owner: str, error: str, *, retry: bool = False) -> bool:
    """Mark the job failed (``retry``: queued again while attempts remain), if ``owner`` holds it."""
    job = session.get(Job, job_id, populate_existing=True)
    if job is None:
        return False
    again = retry and job.attempts < job.max_attempts
    values = dict(error=error, lease_until=None, lease_owner=None)
    if again:
        values.update(status="queued")
    else:
        values.update(status="failed", dedupe=None, finished=time.time())
    res = session.execute(
        update(Job).where(Job.id == job_id, Job.lease_owner == owner, Job.status == "running").values(**values)
        .execution_options(synchronize_session=False))
    session.commit()
    return bool(res.rowcount)


def release(session, owner_prefix: str) -> int:
    """Put back in the queue the running jobs of owners starting with ``owner_prefix``
    (workers stopped on purpose: the attempt is not counted)."""
    res = session.execute(
        update(Job).where(Job.status == "running", Job.lease_owner.startswith(owner_prefix, autoescape=True))
        .values(status="queued", lease_owner=None, lease_until=None, attempts=Job.attempts - 1)
        .execution_options(synchronize_session=False))
    session.commit()
    return res.rowcount or 0
