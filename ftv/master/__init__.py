"""The co-simulation master (built on fmpy): read an SSP, instantiate and connect the
FMUs, propagate and step them, record results, and give the trim a plant to solve on.

One module per job: ``system`` (:class:`~.system.CoSimSystem`: load, connect, propagate,
step), ``adapter`` (one FMU instance over fmpy; the only direct C calls), ``sources``
(where the SSP's files are and the checks before any FMU code runs), ``ssd`` (reading
.ssd/.ssv), ``values`` (typed value conversion), ``graph`` (the propagation order),
``watchdog`` (the step timeout), ``recorder`` and ``results`` (rows, progress, CSV),
``provenance`` (what a result file records), ``errors``; ``plant`` and ``flight`` serve
the trim."""
