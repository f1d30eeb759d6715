"""The column's configuration (batchstill.column.config): values refused by name."""

import dataclasses

import pytest

from batchstill.column import Charge, Column, Operation, TrayGeometry


@pytest.mark.parametrize("field,value", [
    ("murphree_efficiency", 0.0), ("murphree_efficiency", 1.5), ("drum_holdup", -1.0),
    ("n_trays", 0), ("pressure", -101325.0), ("drum_min_holdup", 2000.0)])
def test_column_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=f"Column.{field}"):
        dataclasses.replace(Column(), **{field: value})


def test_geometry_and_operation_reject_bad_values():
    with pytest.raises(ValueError, match="weir_length"):
        TrayGeometry(weir_length=1.0)  # longer than the diameter
    with pytest.raises(ValueError, match="heat_input"):
        Operation(heat_input=-1.0)
    with pytest.raises(ValueError, match="composition"):
        Charge(composition=1.2)
