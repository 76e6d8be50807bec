"""The settings of one service (frozen, shared by the server, its workers and the CLI)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

#: options of ``gripselect plan`` that a plan request passes as they are: those of them
#: that this gripselect's batch Settings has (checked by Settings.validate, as the batch
#: checks them), so that the service takes the planner's newer options without a change
PASS_KEYS = ("handover", "handover_clearance", "min_contact_width")

#: the default upload limit: 64 MiB
DEFAULT_MAX_UPLOAD = 64 * 1024 * 1024


@dataclass(frozen=True)
class ServiceConfig:
    """One service's settings.

    data : the data directory (files, and the SQLite database unless ``db`` is given).
    db : SQLAlchemy URL; None: ``sqlite:///<data>/gripselect.db``.
    workers : worker processes that plan (0: none, the server only queues).
    timeout_s / memory_mb : limits of one job in a worker (as ``gripselect batch``'s).
    lease_s : seconds a claimed job stays claimed without a heartbeat; after it a job
        whose worker died is claimed again.
    max_attempts : claims of one job before it is marked failed.
    public_read : reads without a token.
    cors_origins : origins allowed by CORS (empty: CORS off).
    max_upload : bytes of one upload.
    """

    data: Path = Path("gripselect-data")
    db: str | None = None
    workers: int = 1
    timeout_s: float | None = 300.0
    memory_mb: float | None = 4096.0
    lease_s: float = 30.0
    max_attempts: int = 3
    public_read: bool = False
    cors_origins: tuple[str, ...] = ()
    max_upload: int = DEFAULT_MAX_UPLOAD
    scheduler: str | None = None

    @property
    def url(self) -> str:
        if self.db:
            return self.db
        return f"sqlite:///{(Path(self.data).resolve() / 'gripselect.db').as_posix()}"

    def to_dict(self) -> dict:
        return {"data": str(self.data), "db": self.db, "workers": self.workers, "timeout_s": self.timeout_s,
                "memory_mb": self.memory_mb, "lease_s": self.lease_s, "max_attempts": self.max_attempts,
                "public_read": self.public_read, "cors_origins": list(self.cors_origins),
                "max_upload": self.max_upload, "scheduler": self.scheduler}

    @classmethod
    def from_dict(cls, d: dict) -> "ServiceConfig":
        d = dict(d)
        d["data"] = Path(d["data"])
        d["cors_origins"] = tuple(d.get("cors_origins") or ())
        return cls(**d)
