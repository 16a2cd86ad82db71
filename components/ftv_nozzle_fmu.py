"""FTVNozzle FMU: the twin co-flow Coanda nozzles turn each engine's thrust by the
deflection the co-flow map gives, at the thrust-vector points (seed eqs. 2, 5)."""

from ftv.core.fmi.slave import Experiment, FtvSlave, Var
from ftv.core.propulsion.nozzle import THRUST_TURNED, ThrustVectorPoints, twin_nozzle_loads
from ftv.core.vehicle import load_vehicle

_V = load_vehicle()
_IN = ("thrust_L", "thrust_R", "alpha_T_L", "alpha_T_R", "beta_T", "thrust_ratio_L",
       "thrust_ratio_R", "ram_drag_L", "ram_drag_R", "alpha", "beta")  # fmt: skip


def _tp(name):
    p = _V[f"thrust_point.{name}"]
    return Var(
        name, "parameter", start=p.si()[0], unit="m", description=f"{p.description} ({p.source})"
    )


class FTVNozzle(FtvSlave):
    model_name = "FTVNozzle"
    init_inputs = ()  # initialize reads parameters only
    stateless = True  # the loads of the current thrusts and deflections (eqs. 2, 5)
    description = (
        "Twin co-flow FTV nozzles: thrust of each engine turned by (alpha_T, beta_T) at "
        "r = (-XT, -+YT, ZT); body force and moment about the C.G. (AIAA 2006-4980 eqs. 2, 5)"
    )
    default_experiment = Experiment(start=0.0, stop=15.0, step=0.01)

    variables = (
        Var("thrust_L", "input", start=0.0, unit="N",
            description="left engine net thrust before turning (negative at a low spool "
                        "speed in flight: ram drag above the gross thrust)"),
        Var("thrust_R", "input", start=0.0, unit="N",
            description="right engine net thrust before turning (negative at a low spool "
                        "speed in flight: ram drag above the gross thrust)"),
        Var("alpha_T_L", "input", start=0.0, unit="rad", range=(-1.2, 1.2),
            description="left jet pitch deflection (negative pitches the nose up)"),
        Var("alpha_T_R", "input", start=0.0, unit="rad", range=(-1.2, 1.2),
            description="right jet pitch deflection"),
        Var("beta_T", "input", start=0.0, unit="rad", range=(-1.2, 1.2),
            description="common jet yaw deflection"),
        Var("thrust_ratio_L", "input", start=1.0, unit="1", range=(0.0, 1.0),
            description="left turned-jet thrust / unturned thrust (co-flow map)"),
        Var("thrust_ratio_R", "input", start=1.0, unit="1", range=(0.0, 1.0),
            description="right turned-jet thrust / unturned thrust (co-flow map)"),
        Var("mdot_p_L", "input", start=0.0, unit="kg/s", range=(0.0, None),
            description="left engine primary (nozzle) mass flow"),
        Var("mdot_p_R", "input", start=0.0, unit="kg/s", range=(0.0, None),
            description="right engine primary (nozzle) mass flow"),
        Var("ms_total_L", "input", start=0.0, unit="1", range=(0.0, None),
            description="left secondary / primary mass-flow ratio, all slots"),
        Var("ms_total_R", "input", start=0.0, unit="1", range=(0.0, None),
            description="right secondary / primary mass-flow ratio, all slots"),
        Var("ram_drag_L", "input", start=0.0, unit="N", range=(0.0, None),
            description="left engine ram drag (intake air flow x V), along the flight path"),
        Var("ram_drag_R", "input", start=0.0, unit="N", range=(0.0, None),
            description="right engine ram drag (intake air flow x V), along the flight path"),
        Var("alpha", "input", start=0.0, unit="rad", range=(-3.2, 3.2),
            description="angle of attack (direction of the ram drag)"),
        Var("beta", "input", start=0.0, unit="rad", range=(-1.6, 1.6),
            description="sideslip angle (direction of the ram drag)"),
        _tp("XT"), _tp("YT"), _tp("ZT"),
        Var("thrust_turned", "parameter", type=int, items=THRUST_TURNED, start=1,
            description="what the Coanda surface turns: gross = the jet (gross thrust; the "
                        "ram drag acts along the flight path), net = the net thrust (AIAA "
                        "2006-4980 eq. 5 as the seed applies it)"),
        *(Var(f"F_{a}", "output", unit="N", depends_on=_IN,
              description=f"propulsive force, body {a} axis") for a in "xyz"),
        *(Var(f"M_{a}", "output", unit="N.m", depends_on=_IN,
              description=f"propulsive moment about the C.G., body {a} axis") for a in "xyz"),
        Var("mdot_s_L", "output", unit="kg/s", depends_on=("mdot_p_L", "ms_total_L"),
            description="left secondary mass flow"),
        Var("mdot_s_R", "output", unit="kg/s", depends_on=("mdot_p_R", "ms_total_R"),
            description="right secondary mass flow"),
    )  # fmt: skip

    def initialize(self, t0: float) -> None:
        self.points = ThrustVectorPoints(self.XT, self.YT, self.ZT)

    def outputs(self, t: float) -> None:
        f, m = twin_nozzle_loads(
            self.points,
            self.thrust_L,
            self.thrust_R,
            self.alpha_T_L,
            self.alpha_T_R,
            self.beta_T,
            turned=THRUST_TURNED[self.thrust_turned - 1],
            ram_drag_L_N=self.ram_drag_L,
            ram_drag_R_N=self.ram_drag_R,
            alpha=self.alpha,
            beta=self.beta,
            thrust_ratio_L=self.thrust_ratio_L,
            thrust_ratio_R=self.thrust_ratio_R,
        )
        self.F_x, self.F_y, self.F_z = f
        self.M_x, self.M_y, self.M_z = m
        self.mdot_s_L = self.ms_total_L * self.mdot_p_L
        self.mdot_s_R = self.ms_total_R * self.mdot_p_R


class FTVNozzleNet(FTVNozzle):
    """The same nozzles with the seed's convention as the start value (SSP variants that
    reproduce the seed): eq. (5) turns the net thrust."""

    model_name = "FTVNozzleNet"
    description = (
        "Twin co-flow FTV nozzles, seed convention: the net thrust of each engine turned by "
        "(alpha_T, beta_T) (AIAA 2006-4980 eqs. 2, 5); set thrust_turned = gross for the jet"
    )
    variables = tuple(
        Var(v.name, v.causality, type=int, items=THRUST_TURNED, start=2,
            description=v.description) if v.name == "thrust_turned" else v
        for v in FTVNozzle.variables
    )  # fmt: skip
