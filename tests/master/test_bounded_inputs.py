"""Bounded XML (issue 26, item 4): what an SSD, SSV, SSM or modelDescription declares
is counted in a streaming pass that stops at its cap, before a tree is built; a file past
a cap is refused with its count, in bounded memory and about a second. The caps are set
like WINDQUAD_FMU_MAX_* (master/fmi/xml_limits.py; docs/safety.md)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from windquad_cosim.errors import SystemDescriptionError
from windquad_cosim.master.fmi import unpack
from windquad_cosim.master.fmi.xml_limits import LIMITS, check_declared
from windquad_cosim.master.ssp.xml import parse_xml

SSD_HEAD = ('<?xml version="1.0" encoding="UTF-8"?>\n<ssd:SystemStructureDescription version="1.0" name="big" '
            'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
            'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"><ssd:System name="root"><ssd:Elements>')
SSD_TAIL = "</ssd:Elements></ssd:System></ssd:SystemStructureDescription>"
SSV_HEAD = ('<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet version="1.0" name="p" '
            'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"><ssv:Parameters>')
SSV_TAIL = "</ssv:Parameters></ssv:ParameterSet>"


def big_ssp(path: Path, components: int) -> Path:
    body = "".join(f'<ssd:Component name="c{i}" source="resources/x.fmu"/>' for i in range(components))
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", SSD_HEAD + body + SSD_TAIL)
    return path


@pytest.mark.slow
def test_an_ssp_of_100000_components_is_refused_with_its_count_in_a_second_and_bounded_memory(tmp_path):
    ssp = big_ssp(tmp_path / "big.ssp", 100_000)
    assert ssp.stat().st_size < 4 << 20
    probe = ("import resource, sys, time\nfrom windquad_cosim.master.ssp import read_ssp\n"
             "from windquad_cosim.errors import SystemDescriptionError\n"
             "base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\nt = time.process_time()\n"
             "try:\n    read_ssp(sys.argv[1])\nexcept SystemDescriptionError as e:\n    print(e)\n"
             "print('seconds', time.process_time() - t)\n"
             "print('grew_kib', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base)\n")
    done = subprocess.run([sys.executable, "-c", probe, str(ssp)], capture_output=True, text=True, timeout=120)
    out = done.stdout
    assert "more than 10000 components (counting stopped at 10001)" in out, out + done.stderr
    assert "WINDQUAD_XML_MAX_COMPONENTS" in out
    seconds = float(out.split("seconds ")[1].split()[0])
    grew = int(out.split("grew_kib ")[1].split()[0])
    assert seconds < 2.0, seconds
    assert grew < 100 * 1024, f"memory grew by {grew} KiB"


@pytest.mark.slow
def test_an_ssv_of_a_million_parameters_stops_counting_at_the_cap(tmp_path):
    ssv = tmp_path / "p.ssv"
    with ssv.open("w") as f:
        f.write(SSV_HEAD)
        for i in range(1_000_000):
            f.write(f'<ssv:Parameter name="p{i}"><ssv:Real value="1"/></ssv:Parameter>')
        f.write(SSV_TAIL)
    t = time.process_time()  # CPU time: the machine's other load is not this test's
    with pytest.raises(SystemDescriptionError, match=r"more than 100000 parameters \(counting stopped at 100001\)"):
        parse_xml(ssv, "p.ssv")
    assert time.process_time() - t < 2.0


@pytest.mark.parametrize("kind,element", [("connectors", "Connector"), ("connections", "Connection"),
                                          ("parameters", "MappingEntry"), ("elements", "Annotation")])
def test_each_xml_limit_can_be_configured_and_names_its_variable(tmp_path, monkeypatch, kind, element):
    path = tmp_path / "x.xml"
    path.write_text("<root>" + f"<{element}/>" * 20 + "</root>")
    monkeypatch.setenv(LIMITS[kind][0], "5")
    with pytest.raises(SystemDescriptionError, match=f"more than 5 {kind} .*{LIMITS[kind][0]}=5"):
        check_declared(path, "x.xml")
    monkeypatch.setenv(LIMITS[kind][0], "50")
    check_declared(path, "x.xml")
    monkeypatch.setenv(LIMITS[kind][0], "many")
    with pytest.raises(SystemDescriptionError, match="expected a positive whole number"):
        check_declared(path, "x.xml")


def test_a_model_description_with_more_variables_than_the_cap_is_refused(tmp_path, monkeypatch, built_fmus):
    fmu = tmp_path / "plant.fmu"
    shutil.copy(built_fmus[("plant", "2.0")], fmu)
    monkeypatch.setenv("WINDQUAD_XML_MAX_VARIABLES", "3")
    with pytest.raises(SystemDescriptionError, match=r"modelDescription.xml declares more than 3 variables"):
        unpack(fmu)


def test_a_duplicate_ssv_parameter_is_refused_not_one_value_winning(tmp_path):
    from tests.master.test_ssp import STRAIGHT, _rewrite, invoke

    line = tmp_path / "line.ssp"
    assert invoke("export-ssp", STRAIGHT, "-o", line).exit_code == 0
    text = zipfile.ZipFile(line).read("SystemStructure.ssd").decode()
    start = text.index("<ssv:Parameter ")
    first = text[start:text.index("</ssv:Parameter>", start) + len("</ssv:Parameter>")]
    doubled = _rewrite(line, tmp_path / "doubled.ssp", edit=lambda s: s.replace(first, first + first, 1))
    result = invoke("simulate", doubled)
    assert result.exit_code == 1, result.output
    assert "more than once" in result.output and "(2 times)" in result.output
