"""check-interface of an FMU without a binary for this platform (an FMU from another
machine): its variables may fit the role, but it cannot run here, and that is said as
simulate says it, not passed as compatible."""

from __future__ import annotations

import zipfile

from windquad_cosim.campaign.roles import interface_findings
from windquad_cosim.paths import built_fmu


def test_an_fmu_without_a_binary_for_this_platform_is_not_compatible_and_says_why(tmp_path):
    source = built_fmu("controller")
    copy = tmp_path / "controller_windows_only.fmu"
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(copy, "w") as dst:
        for info in src.infolist():
            if not info.filename.startswith("binaries/"):
                dst.writestr(info, src.read(info))
    assert interface_findings(source, "controller")[0] == []
    problems, _ = interface_findings(copy, "controller")
    assert len(problems) == 1
    assert problems[0].startswith("controller_windows_only.fmu has no binary for this platform (binaries/")
