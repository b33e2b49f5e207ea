"""Prefect flows composed from ``tasks``: ``text_to_robot``, ``evolve``, ``curriculum``,
``compare`` (preferences), ``experiment`` and ``pipeline`` (all of them, behind ``t2r run``);
``runners`` picks the task runner (local process pool, Dask, Ray)."""
