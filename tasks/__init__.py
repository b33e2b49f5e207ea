"""Prefect task wrappers around the ``t2r`` stage functions (thin: no algorithm lives here).

``common`` (cache policy with code version, retries, killable isolation), ``stages`` (text → mesh,
mesh → URDF bank, standing check), ``evaluation`` (evaluate a robot; the outer loop's pool seam),
``experiments`` (the paper's comparisons)."""
