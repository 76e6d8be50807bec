"""The workcell service: parts, devices, cells and plans behind an HTTP API (``gripselect serve``).

Install with ``pip install 'gripselect[service]'``.  Modules:

- :mod:`.config`    the settings of one service (data directory, database URL, limits);
- :mod:`.db`        SQLAlchemy 2 models, engines and the migration check;
- :mod:`.store`     content-addressed files under the data directory;
- :mod:`.jobs`      the job queue in the database: enqueue, claim with a lease, finish;
- :mod:`.worker`    worker processes (planning under time and memory limits) and their supervisor;
- :mod:`.app`       the FastAPI application and the page at ``/``.

Nothing here is imported by ``import gripselect``; docs/service.md describes the API.
"""
