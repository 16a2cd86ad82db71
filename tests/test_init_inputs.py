"""``init_inputs`` (issue 30): in initialization mode a write of an input that a class
declares ``initialize`` does not read runs no ``initialize`` again. Each claim is checked
by perturbation against the path that initializes again:

* for every component class that declares ``init_inputs``, an instance that read its
  outputs at one set of inputs and then had its other inputs written (no ``initialize``
  again) gives, bit for bit, the outputs of a fresh instance initialized with the same
  inputs from the start (the reference: ``initialize`` run at the final inputs);
* the check can fail: a probe class whose ``initialize`` reads an input it does not
  declare is caught by it, and an ``init_inputs`` naming no input is refused;
* the declared inputs and every parameter still initialize again.

(The composed system's trims with and without it: tests/test_fmu_tracked_writes.py, whose
reference path ``FTV_FMU_CHECK_ALL=1`` initializes again at every write.)
"""

from __future__ import annotations

import struct
import sys
from pathlib import Path

import pytest

from ftv.core.fmi.errors import FmuDeclarationError
from ftv.core.fmi.slave import FtvSlave, Var

ROOT = Path(__file__).resolve().parent.parent


def _component(module: str, name: str):
    sys.path.insert(0, str(ROOT / "components"))
    try:
        return getattr(__import__(module), name)
    finally:
        sys.path.remove(str(ROOT / "components"))


#: (components module, class, parameters set before initialization)
DECLARING = [
    ("airframe_fmu", "Airframe", {}),
    ("twin_engine_fmu", "TwinEngine", {"start_steady": True}),
    ("twin_engine_fmu", "TwinEngine", {"start_steady": False}),
    ("ftv_nozzle_fmu", "FTVNozzle", {}),
    ("ftv_nozzle_fmu", "FTVNozzleNet", {}),
    ("bleed_penalty_fmu", "BleedPenaltyEngine", {}),
    ("coflow_map_fmu", "CoflowMapQuadratic", {}),
    ("coflow_map_fmu", "CoflowMapTabulated", {}),
]


def _moved(s, k: int) -> float:
    """Input ``s``'s start value moved by k percent of its magnitude (at least k/100),
    kept inside its range."""
    v = float(s.start) + k * 0.01 * max(abs(float(s.start)), 1.0)
    if s.hi is not None:
        v = min(v, s.hi)
    if s.lo is not None:
        v = max(v, s.lo)
    return v


def _outputs(cls, params: dict, first: dict, then: dict | None) -> list[bytes]:
    """An instance in initialization mode with ``params`` and the inputs ``first``
    written, its outputs read; then (if given) the inputs ``then`` written and the
    outputs read again. Every output's 8 bytes at the last read."""
    inst = cls(instance_name="probe", resources=str(ROOT / "components"))
    by = cls._ftv_by_name
    inst.setup_experiment(0.0)
    inst.enter_initialization_mode()
    for n, v in params.items():
        s = by[n]
        setter = {"Real": inst.set_real, "Integer": inst.set_integer}.get(s.type)
        (setter or inst.set_boolean)([s.vr], [v])
    outs = [s.vr for s in cls._ftv_table if s.causality == "output" and s.type == "Real"]
    values = None
    for inputs in (first, then) if then is not None else (first,):
        inst.set_real([by[n].vr for n in inputs], list(inputs.values()))
        values = inst.get_real(outs)
        errors = [m.msg for m in inst.log_queue if m.status >= 3]
        assert not errors, errors
    return [struct.pack("<d", v) for v in values]


def _claim_holds(cls, params: dict) -> bool:
    """The outputs after a write of the undeclared inputs (no ``initialize`` again) are
    those of an instance initialized at the same inputs from the start."""
    real_inputs = [s for s in cls._ftv_table if s.causality == "input" and s.type == "Real"]
    free = [s for s in real_inputs if s.name not in cls.init_inputs]
    assert free, f"{cls.__name__}: no undeclared input to write"
    first = {s.name: _moved(s, 1) for s in real_inputs}
    then = {s.name: _moved(s, 3) for s in free}
    fast = _outputs(cls, params, first, then)
    reference = _outputs(cls, params, {**first, **then}, None)
    return fast == reference


@pytest.mark.parametrize(("module", "name", "params"), DECLARING)
def test_declared_init_inputs_hold(module, name, params):
    cls = _component(module, name)
    assert cls.init_inputs is not None
    assert _claim_holds(cls, params)


class _Probe(FtvSlave):
    """``initialize`` keeps ``k u`` in its state (``u0``): ``y = u0 + w``."""

    model_name = "FtvInitInputsProbe"
    description = "init_inputs checks (tests/test_init_inputs.py)"
    variables = (
        Var("u", "input", start=1.0, unit="1", description="read by initialize"),
        Var("w", "input", start=0.0, unit="1", description="read by outputs only"),
        Var("k", "parameter", start=1.0, unit="1", description="read by initialize"),
        Var(
            "y", "output", unit="1", description="u at initialization + w", depends_on=("u", "w")
        ),  # fmt: skip
    )
    init_inputs = ("u",)

    def initialize(self, t0):
        self.u0 = self.k * self.u

    def outputs(self, t):
        self.y = self.u0 + self.w


class _FalseProbe(_Probe):
    model_name = "FtvInitInputsFalseProbe"
    init_inputs = ()  # false: initialize reads u


def test_the_check_catches_a_false_declaration():
    assert _claim_holds(_Probe, {})
    assert not _claim_holds(_FalseProbe, {})


def test_declared_inputs_and_parameters_initialize_again():
    inst = _Probe(instance_name="p", resources=None)
    vr = {s.name: s.vr for s in _Probe._ftv_table}
    inst.setup_experiment(0.0)
    inst.enter_initialization_mode()
    inst.set_real([vr["u"], vr["w"]], [2.0, 0.5])
    assert inst.get_real([vr["y"]]) == [2.5]
    inst.set_real([vr["w"]], [0.25])  # not read by initialize: u0 stays 2
    assert inst.get_real([vr["y"]]) == [2.25]
    inst.set_real([vr["u"]], [4.0])  # declared: initialize again
    assert inst.get_real([vr["y"]]) == [4.25]
    inst.set_real([vr["k"]], [0.5])  # a parameter: initialize again
    assert inst.get_real([vr["y"]]) == [2.25]
    false = _FalseProbe(instance_name="f", resources=None)
    false.setup_experiment(0.0)
    false.enter_initialization_mode()
    false.set_real([vr["u"], vr["w"]], [2.0, 0.5])
    assert false.get_real([vr["y"]]) == [2.5]
    false.set_real([vr["u"]], [4.0])  # the false claim: initialize is not run again
    assert false.get_real([vr["y"]]) == [2.5]


def test_an_init_input_that_is_no_input_is_refused():
    with pytest.raises(FmuDeclarationError, match=r"init_inputs \['y'\]"):

        class _Bad(_Probe):  # noqa: F841 - the definition is the test
            model_name = "FtvInitInputsBad"
            init_inputs = ("y",)

    with pytest.raises(FmuDeclarationError, match="init_inputs 'u'"):

        class _Str(_Probe):  # noqa: F841
            model_name = "FtvInitInputsStr"
            init_inputs = "u"
