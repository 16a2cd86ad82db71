"""The system catalog (ftv/data/ctat/system.toml, read by ftv.ssp.system): checked against
what it describes, independently of the reader: the component scripts in components/, the
README's list of variants, the vehicle loader; and a malformed catalog is refused by name."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from ftv.core.vehicle import CTAT_DIR, load_vehicle
from ftv.ssp.system import SYSTEM, SYSTEM_TOML, SystemCatalogError, load_system

ROOT = Path(__file__).resolve().parent.parent


def test_every_model_is_a_class_of_its_component_script():
    """[models]: each FMU model names a class defined in the script it is built from."""
    for model, script in SYSTEM.models.items():
        tree = ast.parse((ROOT / "components" / script).read_text(encoding="utf-8"))
        classes = {n.name for n in ast.walk(tree) if isinstance(n, ast.ClassDef)}
        assert model in classes, f"{script} defines no class {model}"


def test_variants_are_the_readme_variants():
    """The README's paragraph on the variants of ssp/CTAT.ssp names the catalog's variants,
    open and closed loop, and no other."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    para = text[text.index("Variants of `ssp/CTAT.ssp`") :].split("\n- ", 1)[0]
    named = set(re.findall(r"`([a-z][a-z-]*)`", para))
    assert named == set(SYSTEM.variants) | set(SYSTEM.closed_loop.open_loop)


def test_variant_models_follow_their_choices():
    """Each variant's FMU per instance is the default one except where it chooses an
    option, and then the option's model; the open-loop variants are distinct systems."""
    seen = set()
    for v in SYSTEM.variants.values():
        for inst, model in v.models.items():
            if inst in v.choices:
                assert model == SYSTEM.options[inst][v.choices[inst]][0], (v.name, inst)
            else:
                assert model == SYSTEM.default_models[inst], (v.name, inst)
        key = tuple(sorted(v.models.items()))
        assert key not in seen, f"{v.name} is the same system as another variant"
        seen.add(key)
    assert SYSTEM.variant_of(coflow_map="tabulated", bleed_penalty="external-air") == (
        "tabulated-map-external-air"
    )
    assert SYSTEM.variant_of(nozzle="net") == "net-thrust"


def test_start_point_is_the_seed_cruise():
    """[start].speed is the seed case study's 288 km/h, in SI."""
    assert SYSTEM.si("start.speed") == pytest.approx(288 / 3.6, rel=1e-15)
    assert SYSTEM.numbers["start.speed"].source.startswith("seed")


def test_vehicle_loader_skips_the_catalog():
    """system.toml sits beside the vehicle data but is not vehicle data."""
    names = load_vehicle().params
    assert (CTAT_DIR / "system.toml").is_file()
    assert not [n for n in names if n.split(".")[0] in ("system", "variants", "start")]


@pytest.mark.parametrize(
    "old, new, word",
    [
        ('nozzle = "net" }', 'nozzle = "jet" }', "'jet'"),
        ('from = "nozzle"\nto = "airframe"', 'from = "nozzle"\nto = "wing"', "nozzle.F_x"),
        ('closed-loop = "default"', 'closed-loop = "nominal"', "'nominal'"),
        ('Airframe = "airframe_fmu.py"\n', "", "'Airframe'"),
    ],
)
def test_malformed_catalog_is_refused(tmp_path, old, new, word):
    text = SYSTEM_TOML.read_text(encoding="utf-8")
    assert old in text
    bad = tmp_path / "system.toml"
    bad.write_text(text.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(SystemCatalogError, match=re.escape(word)):
        load_system(bad)
