"""The C FMUs' one variable table: the binary's defaults, the generated
modelDescription and the controllers' Table 1 agree, because all come from
the table in model.h (and Table 1 from heli_nominal.py)."""

import dataclasses
import shutil

import pytest

from heli_cosim.build import SOURCE_ROOT, nominal_table1
from heli_cosim.c_model import model_description, read_model, table1_header
from heli_cosim.fmu import FmuFile

from heli_nominal import NominalModel


@pytest.mark.parametrize("name", ["HeliPlant", "HeliSignals"])
def test_binary_defaults_equal_the_declared_start_values(fmus, name):
    with FmuFile(fmus[name], name) as f:
        inst = f.instantiate()
        try:
            for typ, getter in (("Real", "getReal"), ("Integer", "getInteger")):
                params = [v for v in f.variables.values() if v.causality == "parameter" and v.type == typ]
                values = inst.call(getter, [v.valueReference for v in params])
                assert len(params) > 0 or typ == "Integer"
                assert [float(x) for x in values] == [float(v.start) for v in params]
        finally:
            inst.free()


def test_table1_is_written_once(fmus, controller_file):
    table1 = dataclasses.asdict(NominalModel())
    assert nominal_table1() == table1
    with FmuFile(fmus["HeliPlant"], "HeliPlant") as plant:
        assert {k: float(plant.variables[k].start) for k in table1} == table1
    assert {k: float(controller_file.variables[f"{k}_nom"].start) for k in table1} == table1


def test_a_changed_row_changes_enum_defaults_and_description_together(tmp_path):
    """Edit one row of a copy of the plant's table: the description follows."""
    for src in list((SOURCE_ROOT / "plant" / "sources").iterdir()) + [SOURCE_ROOT / "c_common" / "model_api.h"]:
        shutil.copy2(src, tmp_path / src.name)
    (tmp_path / "table1.h").write_text(table1_header(nominal_table1()))
    text = (tmp_path / "model.h").read_text()
    (tmp_path / "model.h").write_text(text.replace('X(V_max, PARAMETER, REAL, 24, "V"', 'X(V_max, PARAMETER, REAL, 12, "V"'))
    model = read_model([tmp_path])
    v_max = next(v for v in model.variables if v.name == "V_max")
    assert v_max.start == 12.0 and v_max.value_reference == 19 and v_max.unit == "V" and v_max.min == "1e-12"
    assert '<ScalarVariable name="V_max" valueReference="19"' in model_description(model)
    assert 'start="12"' in model_description(model)
    theta = next(v for v in model.variables if v.name == "theta")
    assert theta.depends_on == ("theta_0", "encoder_counts_pitch") and theta.causality == "output"


def test_table_1_names_and_units_have_one_source_each():
    """Outside the FMUs the Table 1 names are names.TABLE1_PARAMETERS; inside, the fields of
    heli_nominal.NominalModel and the controllers' *_nom parameters: all the same, in the same
    order.  The units' base exponents are heli_fmu_common.UNITS for both kinds of FMU."""
    import dataclasses
    import heli_fmu_common
    import heli_nominal
    from heli_cosim.c_model import UNIT_DEFINITIONS
    from heli_cosim.names import TABLE1_PARAMETERS
    assert tuple(f.name for f in dataclasses.fields(heli_nominal.NominalModel)) == TABLE1_PARAMETERS
    assert heli_fmu_common.NOMINAL_NAMES == TABLE1_PARAMETERS
    assert UNIT_DEFINITIONS == {u: {b: int(e) for b, e in exps.items()} for u, exps in heli_fmu_common.UNITS.items()}
