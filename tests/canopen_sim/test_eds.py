"""The project's CiA 402 and CiA 401 EDS files load with the canopen library and hold every contract object."""
from __future__ import annotations

from pathlib import Path

import canopen
import pytest
from canopen.objectdictionary import ODArray, ODRecord, ODVariable, datatypes

EDS_DIR = Path(__file__).resolve().parents[2] / "protocol" / "eds"
CIA402 = EDS_DIR / "vsbench-cia402.eds"
CIA401 = EDS_DIR / "vsbench-cia401.eds"

# Objects the host and the simulator rely on (index -> subindices that must exist, () for a VAR).
CIA402_OBJECTS = {
    0x1000: (), 0x1001: (), 0x1005: (), 0x1014: (), 0x1016: (1,), 0x1017: (), 0x1018: (1, 2, 3, 4),
    0x1400: (1, 2), 0x1401: (1, 2), 0x1600: tuple(range(1, 9)), 0x1601: tuple(range(1, 9)),
    0x1800: (1, 2, 3, 5), 0x1801: (1, 2, 3, 5), 0x1A00: tuple(range(1, 9)), 0x1A01: tuple(range(1, 9)),
    0x603F: (), 0x6007: (), 0x6040: (), 0x6041: (), 0x605A: (), 0x6060: (), 0x6061: (), 0x6064: (),
    0x6065: (), 0x606C: (), 0x6077: (), 0x6078: (), 0x607A: (), 0x607D: (1, 2), 0x6081: (), 0x6083: (),
    0x6084: (), 0x60FF: (),
}
CIA401_OBJECTS = {
    0x1000: (), 0x1001: (), 0x1016: (1,), 0x1017: (), 0x1018: (1, 2, 3, 4),
    **{0x1400 + k: (1, 2) for k in (1, 2, 3)}, **{0x1600 + k: tuple(range(1, 9)) for k in (1, 2, 3)},
    **{0x1800 + k: (1, 2, 3, 5) for k in (1, 2, 3)}, **{0x1A00 + k: tuple(range(1, 9)) for k in (1, 2, 3)},
    0x6401: tuple(range(1, 13)), 0x6411: tuple(range(1, 9)), 0x6000: (1,), 0x6200: (1,),
}


def _mapping(od, map_index: int) -> list[tuple[int, int, int]]:
    """The default mapping of a PDO map record as (index, subindex, bits) triples."""
    record = od[map_index]
    count = record[0].default
    return [(v >> 16, (v >> 8) & 0xFF, v & 0xFF) for v in (record[s].default for s in range(1, count + 1))]


def _cob(od, comm_index: int) -> int:
    return od[comm_index][1].default


@pytest.mark.parametrize("path,objects", [(CIA402, CIA402_OBJECTS), (CIA401, CIA401_OBJECTS)],
                         ids=["cia402", "cia401"])
def test_eds_loads_and_has_every_contract_object(path, objects):
    od = canopen.objectdictionary.import_od(str(path), 5)
    for index, subs in objects.items():
        assert index in od, f"{path.name}: 0x{index:04X} missing"
        obj = od[index]
        if not subs:
            assert isinstance(obj, ODVariable), f"0x{index:04X} should be a VAR"
        else:
            assert isinstance(obj, (ODRecord, ODArray)), f"0x{index:04X} should have subindices"
            for sub in subs:
                assert sub in obj, f"{path.name}: 0x{index:04X} sub {sub} missing"
            if not 0x1600 <= index <= 0x17FF and not 0x1A00 <= index <= 0x1BFF:   # map sub 0 = count in use
                assert obj[0].default >= max(subs), f"0x{index:04X} sub 0"


def test_cia402_device_type_types_and_default_pdos():
    n = 5
    od = canopen.objectdictionary.import_od(str(CIA402), n)
    assert od[0x1000].default & 0xFFFF == 402
    assert od[0x1014].default == 0x80 + n
    assert od[0x1005].default == 0x80
    for index, dtype in ((0x6040, datatypes.UNSIGNED16), (0x6041, datatypes.UNSIGNED16),
                         (0x6060, datatypes.INTEGER8), (0x6064, datatypes.INTEGER32),
                         (0x607A, datatypes.INTEGER32), (0x60FF, datatypes.INTEGER32),
                         (0x606C, datatypes.INTEGER32), (0x6078, datatypes.INTEGER16),
                         (0x6065, datatypes.UNSIGNED32), (0x6081, datatypes.UNSIGNED32)):
        assert od[index].data_type == dtype, f"0x{index:04X}"
    assert od[0x607D][1].data_type == od[0x607D][2].data_type == datatypes.INTEGER32
    assert od[0x6041].access_type == "ro" and od[0x6040].access_type == "rw"
    assert [_cob(od, 0x1400), _cob(od, 0x1401), _cob(od, 0x1800), _cob(od, 0x1801)] == [
        0x200 + n, 0x300 + n, 0x180 + n, 0x280 + n]
    assert _mapping(od, 0x1600) == [(0x6040, 0, 16), (0x607A, 0, 32)]
    assert _mapping(od, 0x1601) == [(0x6040, 0, 16), (0x60FF, 0, 32)]
    assert _mapping(od, 0x1A00) == [(0x6041, 0, 16), (0x6064, 0, 32)]
    assert _mapping(od, 0x1A01) == [(0x606C, 0, 32), (0x6078, 0, 16)]
    for index in (0x6040, 0x6041, 0x6064, 0x607A, 0x60FF, 0x606C, 0x6078):
        assert od[index].pdo_mappable, f"0x{index:04X}"


def test_cia401_device_type_and_default_pdos():
    n = 9
    od = canopen.objectdictionary.import_od(str(CIA401), n)
    device_type = od[0x1000].default
    assert device_type & 0xFFFF == 401
    assert device_type & (1 << 18) and device_type & (1 << 19), "analog input and output bits"
    for s in range(1, 13):
        assert od[0x6401][s].data_type == datatypes.INTEGER16 and od[0x6401][s].pdo_mappable
    for s in range(1, 9):
        assert od[0x6411][s].data_type == datatypes.INTEGER16 and od[0x6411][s].access_type == "rw"
    assert [_cob(od, 0x1801), _cob(od, 0x1802), _cob(od, 0x1803)] == [0x280 + n, 0x380 + n, 0x480 + n]
    assert [_cob(od, 0x1401), _cob(od, 0x1402)] == [0x300 + n, 0x400 + n]
    assert _mapping(od, 0x1A01) == [(0x6401, s, 16) for s in (1, 2, 3, 4)]
    assert _mapping(od, 0x1A02) == [(0x6401, s, 16) for s in (5, 6, 7, 8)]
    assert _mapping(od, 0x1A03) == [(0x6401, s, 16) for s in (9, 10, 11, 12)]
    assert _mapping(od, 0x1601) == [(0x6411, s, 16) for s in (1, 2, 3, 4)]
    assert _mapping(od, 0x1602) == [(0x6411, s, 16) for s in (5, 6, 7, 8)]
    for comm in (0x1801, 0x1802, 0x1803):
        assert od[comm][2].default == 255


def test_eds_files_are_installed_as_package_data():
    text = (Path(__file__).resolve().parents[2] / "pyproject.toml").read_text()
    assert '"eds/*.eds"' in text
