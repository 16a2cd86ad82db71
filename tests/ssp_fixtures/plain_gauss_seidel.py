"""The master's algebraic-loop solve as it was before issue 14's loop entry order and
start: members in index order, every member that changed behind the connections read
before the first sweep. Tests fly and trim with it to check that the faster solve gives
the same numbers, bit for bit."""

from ftv.master.system import CoSimSystem


class PlainGaussSeidel(CoSimSystem):
    def _solve_loop(self, grp):
        grp = sorted(grp)
        for c in grp:
            if self.components[c].dirty:
                self.components[c].get_outputs()
        super()._solve_loop(grp)
