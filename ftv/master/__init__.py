"""The co-simulation master (built on fmpy): read an SSP, instantiate and connect the
FMUs, propagate and step them, record results, and give the trim a plant to solve on."""
