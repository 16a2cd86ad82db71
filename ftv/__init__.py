"""ftv: co-flow fluidic thrust-vectoring trim and secondary-air sizing for the CTAT.

The physics core (``ftv.environment``, ``ftv.models``, ``ftv.aero``, ``ftv.propulsion``)
is plain Python on numpy/scipy. Every import inside this package is relative so that the
package can be vendored, under a unique name, inside each FMU (see ``ftv.fmi``).
"""

__version__ = "0.1.0"
