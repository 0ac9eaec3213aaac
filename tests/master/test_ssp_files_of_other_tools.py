"""SSP files as other tools may write them, within the SSP 1.0 schema, and
mistakes in them: each is read as the standard says or refused naming the
file, the connection or component, the variable and what was expected."""

from __future__ import annotations

import pytest

from tests.master.test_ssp_transforms import _anytypes, fmus  # noqa: F401 (the fixture)
from tests.support.anytype_fmu import build_anytype
from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.master import parse_system, run
from windquad_cosim.master.system import load_system
from windquad_cosim.paths import project_root

BOOLEAN_MAP_AS_DIGITS = (
    '<ssd:Connection startElement="A" startConnector="b_out" endElement="B" endConnector="b_in">'
    '<ssc:BooleanMappingTransformation><ssc:MapEntry source="0" target="1"/>'
    '<ssc:MapEntry source="1" target="0"/></ssc:BooleanMappingTransformation></ssd:Connection>')


def test_a_boolean_mapping_written_with_1_and_0_is_a_boolean_mapping(tmp_path, fmus):  # noqa: F811
    # MapEntry source and target are xs:boolean, whose lexical forms are true, false, 1 and 0
    spec = load_system(_anytypes(tmp_path, fmus, BOOLEAN_MAP_AS_DIGITS))
    assert [str(c) for c in spec.connections] == ["A.b_out -> B.b_in | map false=true true=false"]
    spec.record[:] = [type(spec.connections[0].source).parse("B.b_in", "t")]
    # A's b_out is not b_in = not true = false, mapped to true
    assert run(spec).table.column("B.b_in").to_pylist()[-1] is True


def _enum_system(fmus, transform: str) -> dict:  # noqa: F811
    return {"components": {"A": {"fmu": str(fmus["anytype"]), "parameters": {"e_in": 1}},
                           "B": {"fmu": str(fmus["anytype"])}},
            "connections": [f"A.e_out -> B.e_in | {transform}"], "master": {"step": 0.5, "stop_time": 1.0},
            "record": {"variables": ["B.e_in"]}}


@pytest.mark.parametrize("transform, problem", [
    ("enum lwo=high", "'lwo' is not an item of A.e_out's enumeration"),
    ("enum low=hihg", "'hihg' is not an item of B.e_in's enumeration"),
])
def test_an_enumeration_mapping_of_an_item_the_enumeration_lacks_is_refused(fmus, transform, problem):  # noqa: F811
    with pytest.raises(SystemDescriptionError) as err:
        run(parse_system(_enum_system(fmus, transform), "t.toml"))
    [message] = err.value.problems
    assert message.startswith(f"connection A.e_out -> B.e_in | {transform}: {problem} (its items: ")
    assert "low" in message and "high" in message


def test_an_enumeration_mapping_of_known_items_still_maps(fmus):  # noqa: F811
    assert run(parse_system(_enum_system(fmus, "enum low=high"), "t.toml")).table.column("B.e_in").to_pylist() \
        == [3, 3, 3]


def test_a_system_binding_for_a_component_name_with_a_typo_offers_the_close_component(tmp_path, fmus):  # noqa: F811
    from tests.master.test_ssp_transforms import _gain_only, _inline, _real

    with pytest.raises(SystemDescriptionError) as err:
        load_system(_gain_only(tmp_path, fmus, system_bindings=_inline(_real("Gain.k", 2.0))))
    [message] = err.value.problems
    assert message.startswith("system 'root' parameter binding: parameter 'Gain.k': no component 'Gain' "
                              "(did you mean 'Gain1'?)")


def _enum_value(tmp_path, fmus, item: str):  # noqa: F811
    from tests.master.test_ssp_transforms import _component, _connector, _inline, _ssd

    binding = _inline(f'<ssv:Parameter name="e_in"><ssv:Enumeration value="{item}"/></ssv:Parameter>')
    conn = _connector("e_out", "output", "Integer").replace("<ssc:Integer/>", '<ssc:Enumeration name="Mode"/>')
    return _ssd(tmp_path / "ev", {"anytype": fmus["anytype"]}, _component("A", "anytype", conn, binding))


def test_an_enumeration_value_in_a_parameter_set_is_its_items_integer(tmp_path, fmus):  # noqa: F811
    # SSV's ssv:Enumeration gives an item by name; the FMU is set the item's integer (high = 3)
    spec = load_system(_enum_value(tmp_path, fmus, "high"))
    assert spec.components["A"].parameters == {"e_in": 3}
    spec.record[:] = [type(spec.record[0]).parse("A.e_out", "t")]
    assert run(spec).table.column("A.e_out").to_pylist()[-1] == 3


def test_an_enumeration_value_that_is_not_an_item_is_refused_with_the_items(tmp_path, fmus):  # noqa: F811
    with pytest.raises(SystemDescriptionError) as err:
        load_system(_enum_value(tmp_path, fmus, "hgih"))
    assert err.value.problems == ["component 'A' parameter 'e_in': 'hgih' is not an item of its enumeration in "
                                  "anytype.fmu (its items: low, mid, high)"]


def test_an_enumeration_mapping_of_items_with_spaces_reads_and_prints_them_quoted(tmp_path, fmus):  # noqa: F811
    # Reference-FMUs name their items "Option 1", "Option 2": an SSD maps them as written
    mapping = ('<ssd:Connection startElement="A" startConnector="e_out" endElement="B" endConnector="e_in">'
               '<ssc:EnumerationMappingTransformation><ssc:MapEntry source="Option 1" target="Option &quot;2&quot;"/>'
               '</ssc:EnumerationMappingTransformation></ssd:Connection>')
    spec = load_system(_anytypes(tmp_path, fmus, mapping))
    [connection] = spec.connections
    assert connection.transform.table == (("Option 1", 'Option "2"'),)
    assert str(connection) == 'A.e_out -> B.e_in | enum "Option 1"="Option \\"2\\""'


def test_a_quoted_enumeration_item_in_a_toml_connection_is_one_item(fmus):  # noqa: F811
    spec = parse_system(_enum_system(fmus, 'enum "Option 1"=high low="a b"'), "t.toml")
    assert spec.connections[0].transform.table == (("Option 1", "high"), ("low", "a b"))
    with pytest.raises(SystemDescriptionError, match="'\"Option' is not source=target"):
        parse_system(_enum_system(fmus, 'enum "Option 1=high'), "t.toml")


def test_an_exported_enumeration_connector_names_an_enumeration_the_ssd_defines(tmp_path, fmus):  # noqa: F811
    # SSP 1.0 ssc:Enumeration name "references into the set of defined enumerations ... the Enumerations
    # element of the root element": the export defines each with its FMU's items
    import zipfile

    from lxml import etree

    from windquad_cosim.master.ssp.write import write_ssp

    connection = '<ssd:Connection startElement="A" startConnector="e_out" endElement="B" endConnector="e_in"/>'
    spec = load_system(_anytypes(tmp_path, fmus, connection))
    with zipfile.ZipFile(write_ssp(spec, tmp_path / "e.ssp")) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
    used = {e.get("name") for e in root.iterfind(".//ssd:Connector/ssc:Enumeration", ns)}
    defined = {e.get("name"): [(i.get("name"), i.get("value")) for i in e.iterfind("ssc:Item", ns)]
               for e in root.iterfind("ssd:Enumerations/ssc:Enumeration", ns)}
    assert used == {"Mode"} and defined == {"Mode": [("low", "1"), ("mid", "2"), ("high", "3")]}


def test_an_export_writes_an_enumeration_connector_only_where_a_connection_needs_it_and_libcosim_runs_it(
        tmp_path, fmus):  # noqa: F811
    # libcosim aborts the process at any Enumeration connector, connected or not
    import subprocess
    import sys

    from tests.support.peers import libcosim_missing
    from windquad_cosim.master.ssp.write import write_ssp

    spec = parse_system({"components": {"A": {"fmu": str(fmus["anytype"]), "parameters": {"f64_in": 1.5}}},
                         "master": {"step": 0.5, "stop_time": 1.0}, "record": {"variables": ["A.f64_out"]}}, "t")
    ssp = write_ssp(spec, tmp_path / "one.ssp")
    again = load_system(ssp)
    assert again.components["A"].parameters == {"f64_in": 1.5}
    if libcosim_missing():
        pytest.skip(libcosim_missing())
    code = ("from tests.support.peers import run_libcosim; import sys; "
            f"print(run_libcosim({str(ssp)!r}, 1.0, ['A.f64_out'])['A.f64_out'])")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          cwd=project_root())
    assert proc.returncode == 0, proc.stderr[-500:]
    assert float(proc.stdout.split()[-1]) == 2.5  # f64_out = f64_in + t


def test_an_fmu_file_named_with_uri_characters_exports_to_an_ssp_that_reads_back(tmp_path, fmus):  # noqa: F811
    # '#', '?', '%' and '[' in a file name are a fragment, a query, an escape and invalid in a URI
    import shutil

    from windquad_cosim.master.ssp.write import write_ssp

    odd = shutil.copy(fmus["gain"], tmp_path / "gain #2 ?100% [1].fmu")
    spec = parse_system({"components": {"g": {"fmu": str(odd), "parameters": {"k": 2.0, "u": 1.5}}},
                         "master": {"step": 0.5, "stop_time": 1.0}, "record": {"variables": ["g.y"]}}, "t")
    again = load_system(write_ssp(spec, tmp_path / "odd.ssp"))
    assert again.components["g"].fmu.name == "gain _2 _100_ _1_.fmu"
    assert run(again).table.column("g.y").to_pylist() == [3.0] * 3


SSP2_CONNECTORS = ('<ssd:Connector name="f64_in" kind="input"><ssc:Float64/></ssd:Connector>'
                   '<ssd:Connector name="f64_out" kind="output"><ssc:Float64 unit="m"/></ssd:Connector>'
                   '<ssd:Connector name="i32_in" kind="input"><ssc:Int32/></ssd:Connector>'
                   '<ssd:Connector name="i32_out" kind="output"><ssc:Int32/></ssd:Connector>')


def _ssp2(tmp_path, connectors: str, version: str = "2.0"):
    from tests.master.test_ssp_transforms import _component, _ssd

    any3 = build_anytype("3.0", project_root() / "build" / "test-fmus")
    binding = ('<ssd:ParameterBindings><ssd:ParameterBinding source="a.ssv"/></ssd:ParameterBindings>')
    ssv = ('<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet '
           'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
           f'version="{version}" name="a"><ssv:Parameters>'
           '<ssv:Parameter name="f64_in"><ssv:Float64 value="2.5"/></ssv:Parameter>'
           '<ssv:Parameter name="i32_in"><ssv:Int32 value="-4"/></ssv:Parameter>'
           '</ssv:Parameters></ssv:ParameterSet>')
    connection = ('<ssd:Connection startElement="A" startConnector="i32_out" endElement="B" endConnector="i32_in">'
                  '<ssc:IntegerMappingTransformation><ssc:MapEntry source="-4" target="9"/>'
                  '</ssc:IntegerMappingTransformation></ssd:Connection>')
    return _ssd(tmp_path / "v2", {"anytype3": any3},
                _component("A", "anytype3", connectors, binding) + _component("B", "anytype3", connectors),
                connection, version=version, files={"a.ssv": ssv})


def test_an_ssp_2_document_with_its_typed_connectors_and_values_is_read_and_runs(tmp_path, fmus):  # noqa: F811
    # SSP 2.0 adds Float64, Float32, Int8 ... UInt64 to connectors and parameter values (keeping 1.0's namespaces)
    spec = load_system(_ssp2(tmp_path, SSP2_CONNECTORS))
    assert spec.components["A"].parameters == {"f64_in": 2.5, "i32_in": -4}
    spec.record[:] = [type(spec.record[0]).parse(n, "t") for n in ("A.f64_out", "B.i32_out")]
    table = run(spec).table
    assert table.column("A.f64_out").to_pylist()[0] == 2.5 and table.column("B.i32_out").to_pylist()[-1] == 9


def test_an_ssp_2_connector_of_another_type_than_the_fmus_is_refused_naming_both(tmp_path, fmus):  # noqa: F811
    wrong = SSP2_CONNECTORS.replace('<ssd:Connector name="i32_out" kind="output"><ssc:Int32/>',
                                    '<ssd:Connector name="i32_out" kind="output"><ssc:Int16/>')
    with pytest.raises(SystemDescriptionError) as err:
        load_system(_ssp2(tmp_path, wrong))
    assert "component 'A' connector 'i32_out' is Int16; in anytype3.fmu 'i32_out' is Int32" in err.value.problems


def test_the_ssp_2_types_in_a_1_0_document_are_refused_by_the_1_0_schema(tmp_path, fmus):  # noqa: F811
    with pytest.raises(SystemDescriptionError, match="fails the SSP 1.0 schema"):
        load_system(_ssp2(tmp_path, SSP2_CONNECTORS, version="1.0"))
