"""The FMU side of FMI 2.0: the slave base class, its variable tables, units, file parameters."""
